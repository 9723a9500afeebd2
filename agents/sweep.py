"""``phmarl sweep STUDY.toml``: a grid of checkpoints x team sizes x impairment profiles x seeds.

    name = "paper_comm_study"
    mode = "fast"                       # fast: one process per cell, the team in-process (agents/fast_run.py)
                                        # full: the multi-process co-simulation over Zenoh (agents/launcher.py)
    checkpoints = ["checkpoints/robotarium_navigation"]
    robots = [4, 8, 12, 16]
    profiles = ["perfect", "paper"]     # built-in names or TOML files
    seeds = 10                          # seeds 0..9 (or a list)
    workers = 2                         # cells at once (fast mode)
    [world]                             # world/contract.py WorldConfig (backend, ticks, ...)
    backend = "pybullet"
    ticks = 900
    [parameter]                         # optional: sweep one model parameter of one profile
    profile = "paper"
    model = "bernoulli_loss"
    name = "probability"
    values = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]

The study folder (``runs/sweep/<name>/``) holds the study file, ``cells/<cell>.json`` (a cell is done
when its file exists: an interrupted sweep resumes without rerunning those), the generated
profiles of a parameter sweep, ``results.csv`` (one row per run and robot), ``summary.csv`` and
``summary.md`` (mean and 95% interval over seeds per checkpoint, profile and team size) and plots:
``vs_team_size.png`` (travel distance, travel time, success rate against team size, one line per
profile, the paper's figures) and, with ``[parameter]``, ``vs_parameter.png``.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
import time
import tomllib
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import TextIO

from bus.impairment.profile import load_profile
from configuration import ConfigError, bounds, choices, from_mapping, project_path, to_mapping
from world.contract import WorldConfig

ROBOT_COLUMNS = ("robot", "travel_distance_m", "time_to_goal_s", "final_distance_m", "success", "boundary_errors",
                 "deadline_misses", "failed")
TEAM_COLUMNS = ("success_rate", "collisions", "boundary_errors", "deadline_misses", "travel_distance_mean_m",
                "time_to_goal_mean_s", "final_distance_mean_m")
T_975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228,
         11: 2.201, 12: 2.179, 13: 2.160, 14: 2.145, 15: 2.131, 16: 2.120, 17: 2.110, 18: 2.101, 19: 2.093, 20: 2.086,
         25: 2.060, 30: 2.042}
"""Student's t 0.975 quantiles by degrees of freedom (beyond 30: 1.96)."""


@dataclass(frozen=True)
class ParameterSweep:
    profile: str = "paper"
    model: str = "bernoulli_loss"
    name: str = "probability"
    values: tuple[float, ...] = field(default=(0.0, 0.1, 0.2, 0.3, 0.4, 0.5), metadata=bounds(None, None, min_length=1))


@dataclass(frozen=True)
class StudyConfig:
    name: str = "study"
    mode: str = field(default="fast", metadata=choices("fast", "full"))
    checkpoints: tuple[str, ...] = ("checkpoints/robotarium_navigation",)
    robots: tuple[int, ...] = field(default=(4, 8, 12, 16), metadata=bounds(1, 50, min_length=1))
    profiles: tuple[str, ...] = ("perfect", "paper")
    seeds: int = field(default=10, metadata=bounds(1, 100_000))
    workers: int = field(default=2, metadata=bounds(1, 64))
    r_comm_m: float | None = field(default=None, metadata=bounds(1e-3, 100.0))
    """None: each checkpoint's deployment radius (agents/experiment.py)."""
    world: WorldConfig = WorldConfig(ticks=900)
    parameter: ParameterSweep | None = None

    def validate(self) -> None:
        for checkpoint in self.checkpoints:
            if not (project_path(checkpoint) / "weights.npz").is_file():
                raise ConfigError(f"checkpoints: {checkpoint!r} is not a checkpoint folder (no weights.npz)")
        for profile in self.profiles:
            load_profile(profile)
        if self.parameter is not None:
            base = load_profile(self.parameter.profile)
            kinds = [kind for kind, _ in base.models]
            if self.parameter.model not in kinds:
                raise ConfigError(f"parameter.model: {self.parameter.model!r} is not a model of profile "
                                  f"{self.parameter.profile!r} ({', '.join(kinds) or 'none'})")


@dataclass(frozen=True)
class Cell:
    checkpoint: str
    robots: int
    profile: str
    """A built-in name or a profile file."""
    profile_label: str
    seed: int
    parameter_value: float | None = None

    @property
    def key(self) -> str:
        return f"{Path(self.checkpoint).name}_n{self.robots}_{self.profile_label}_s{self.seed}"


def load_study(path: Path) -> tuple[StudyConfig, str]:
    text = project_path(path).read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: not valid TOML: {error}") from error
    return from_mapping(StudyConfig, data), text


def parameter_profiles(study: StudyConfig, folder: Path) -> list[tuple[str, str, float]]:
    """(profile file, label, value) for each value of the swept parameter, written into ``folder``."""
    sweep = study.parameter
    base = load_profile(sweep.profile).as_dict()
    folder.mkdir(parents=True, exist_ok=True)
    profiles = []
    for value in sweep.values:
        models = [dict(m, **({sweep.name: value} if m["kind"] == sweep.model else {})) for m in base["model"]]
        label = f"{sweep.profile}-{sweep.model}-{sweep.name}-{value:g}"
        path = folder / f"{label}.toml"
        lines = [f'name = "{label}"', f'description = "{sweep.profile} with {sweep.model}.{sweep.name} = {value:g}"']
        if "max_age_ticks" in base:
            lines.append(f"max_age_ticks = {base['max_age_ticks']}")
        for model in models:
            lines.append("\n[[model]]")
            lines += [f"{k} = {json.dumps(v)}" for k, v in model.items()]
        path.write_text("\n".join(lines) + "\n")
        load_profile(path)  # the written file validates
        profiles.append((str(path), label, float(value)))
    return profiles


def cells_of(study: StudyConfig, folder: Path) -> list[Cell]:
    profiles = [(p, Path(p).stem if p.endswith(".toml") else p, None) for p in study.profiles]
    if study.parameter is not None:
        profiles += parameter_profiles(study, folder / "profiles")
    return [Cell(c, n, profile, label, seed, value) for c in study.checkpoints for n in study.robots
            for profile, label, value in profiles for seed in range(study.seeds)]


def run_cell(study: StudyConfig, cell: Cell, scratch: Path) -> dict:
    """One cell's team metrics, in this process (fast) or as a co-simulation (full)."""
    from agents.launcher import load_experiment

    overrides = {"checkpoint": cell.checkpoint, "robots": cell.robots, "profile": cell.profile, "seed": cell.seed,
                 "r_comm_m": study.r_comm_m, "record": study.mode == "full", "run": f"sweep-{cell.key}"[:64].replace(".", "_")}
    world = {k: v for k, v in to_mapping(study.world).items() if k not in ("run", "n_robots", "seed")}
    config, _ = load_experiment(None, {**overrides, "world": world})
    if study.mode == "fast":
        from agents.fast_run import run_fast

        return run_fast(config)
    from agents.launcher import Launcher

    return Launcher(config, scratch / cell.key, out=open(os.devnull, "w")).run()


def _cell_job(study_data: dict, cell: Cell, folder: str) -> tuple[Cell, dict, float]:
    started = time.perf_counter()
    metrics = run_cell(from_mapping(StudyConfig, study_data), cell, Path(folder) / "full_runs")
    return cell, metrics, time.perf_counter() - started


def run_study(study: StudyConfig, text: str | None, folder: Path, out: TextIO = sys.stderr, workers: int | None = None) -> dict:
    folder = Path(folder)
    (folder / "cells").mkdir(parents=True, exist_ok=True)
    if text is not None:
        (folder / "study.toml").write_text(text)
    (folder / "study.json").write_text(json.dumps(to_mapping(study), indent=2) + "\n")
    cells = cells_of(study, folder)
    todo = [c for c in cells if not (folder / "cells" / f"{c.key}.json").exists()]
    print(f"{study.name}: {len(cells)} cells, {len(cells) - len(todo)} already done, {len(todo)} to run "
          f"({study.mode} mode)", file=out, flush=True)
    started = time.perf_counter()
    workers = 1 if study.mode == "full" else (workers or study.workers)
    done = 0

    def record(cell: Cell, metrics: dict, seconds: float) -> None:
        nonlocal done
        done += 1
        payload = {"cell": cell.__dict__, "metrics": metrics, "seconds": seconds}
        partial = folder / "cells" / f"{cell.key}.json.partial"
        partial.write_text(json.dumps(payload) + "\n")
        partial.replace(folder / "cells" / f"{cell.key}.json")
        elapsed = time.perf_counter() - started
        eta = elapsed / done * (len(todo) - done)
        print(f"[{done}/{len(todo)}] {cell.key}: success {metrics['success_rate']:.2f}, {seconds:.1f} s "
              f"(elapsed {elapsed / 60:.1f} min, about {eta / 60:.1f} min left)", file=out, flush=True)

    study_data = to_mapping(study)
    if workers == 1:
        for cell in todo:
            record(*_cell_job(study_data, cell, str(folder)))
    else:
        with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
            for future in as_completed([pool.submit(_cell_job, study_data, cell, str(folder)) for cell in todo]):
                record(*future.result())
    return summarise(study, folder)


def _interval(values: list[float]) -> tuple[float, float]:
    """(mean, half-width of the 95% interval of the mean)."""
    values = [v for v in values if v is not None and not math.isnan(v)]
    if not values:
        return float("nan"), float("nan")
    mean = sum(values) / len(values)
    if len(values) < 2:
        return mean, float("nan")
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (len(values) - 1))
    df = len(values) - 1
    t = T_975.get(df) or (1.96 if df > 30 else T_975[max(k for k in T_975 if k <= df)])
    return mean, t * sd / math.sqrt(len(values))


def summarise(study: StudyConfig, folder: Path) -> dict:
    """results.csv, summary.csv, summary.md and the plots, from the finished cells."""
    cells = cells_of(study, folder)
    finished = [json.loads((folder / "cells" / f"{c.key}.json").read_text()) for c in cells
                if (folder / "cells" / f"{c.key}.json").exists()]
    with (folder / "results.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(("checkpoint", "robots", "profile", "parameter_value", "seed", *ROBOT_COLUMNS, "team_collisions"))
        for entry in finished:
            cell, metrics = entry["cell"], entry["metrics"]
            for robot in metrics["per_robot"]:
                writer.writerow((cell["checkpoint"], cell["robots"], cell["profile_label"], cell["parameter_value"],
                                 cell["seed"], *(robot[c] for c in ROBOT_COLUMNS), metrics["collisions"]))
    groups: dict[tuple, list[dict]] = {}
    for entry in finished:
        cell = entry["cell"]
        groups.setdefault((cell["checkpoint"], cell["profile_label"], cell["parameter_value"], cell["robots"]), []).append(
            entry["metrics"])
    rows = []
    for (checkpoint, profile, value, robots), runs in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1], kv[0][3])):
        row = {"checkpoint": checkpoint, "profile": profile, "parameter_value": value, "robots": robots, "runs": len(runs)}
        for column in TEAM_COLUMNS:
            row[column], row[f"{column}_ci95"] = _interval([r[column] for r in runs])
        rows.append(row)
    if rows:
        with (folder / "summary.csv").open("w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
        (folder / "summary.md").write_text(markdown_table(rows))
        plot_vs_team_size(rows, folder / "vs_team_size.png", study.name)
        if study.parameter is not None:
            plot_vs_parameter(rows, folder / "vs_parameter.png", study.parameter)
    return {"folder": str(folder), "cells": len(cells), "finished": len(finished), "summary": rows}


def markdown_table(rows: list[dict]) -> str:
    lines = ["| profile | robots | runs | travel distance (m) | time to goal (s) | success rate | collisions |",
             "|---|---|---|---|---|---|---|"]

    def cell(row, key, digits):
        mean, half = row[key], row[f"{key}_ci95"]
        if mean is None or math.isnan(mean):
            return "-"
        return f"{mean:.{digits}f}" + ("" if math.isnan(half) else f" +/- {half:.{digits}f}")

    for row in rows:
        lines.append(f"| {row['profile']} | {row['robots']} | {row['runs']} | {cell(row, 'travel_distance_mean_m', 2)} | "
                     f"{cell(row, 'time_to_goal_mean_s', 1)} | {cell(row, 'success_rate', 2)} | {cell(row, 'collisions', 0)} |")
    return "\n".join(lines) + "\n"


def plot_vs_team_size(rows: list[dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot

    figure, axes = pyplot.subplots(1, 3, figsize=(13, 3.6))
    panels = (("travel_distance_mean_m", "travel distance (m)"), ("time_to_goal_mean_s", "travel time to goal (s)"),
              ("success_rate", "success rate"))
    profiles = sorted({(r["checkpoint"], r["profile"]) for r in rows if r["parameter_value"] is None})
    for axis, (key, label) in zip(axes, panels):
        for checkpoint, profile in profiles:
            series = sorted((r for r in rows if (r["checkpoint"], r["profile"]) == (checkpoint, profile)
                             and r["parameter_value"] is None), key=lambda r: r["robots"])
            axis.errorbar([r["robots"] for r in series], [r[key] for r in series],
                          yerr=[0 if math.isnan(r[f"{key}_ci95"]) else r[f"{key}_ci95"] for r in series],
                          marker="o", capsize=3, label=profile if len({c for c, _ in profiles}) == 1 else f"{profile} ({Path(checkpoint).name})")
        axis.set_xlabel("robots")
        axis.set_ylabel(label)
        axis.set_xticks(sorted({r["robots"] for r in rows}))
    axes[2].set_ylim(-0.02, 1.02)
    axes[0].legend()
    figure.suptitle(f"{title}: mean and 95% interval over seeds")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    pyplot.close(figure)


def plot_vs_parameter(rows: list[dict], path: Path, sweep: ParameterSweep) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot

    figure, axes = pyplot.subplots(1, 2, figsize=(9, 3.6))
    swept = [r for r in rows if r["parameter_value"] is not None]
    for axis, (key, label) in zip(axes, (("success_rate", "success rate"), ("final_distance_mean_m", "final distance (m)"))):
        for robots in sorted({r["robots"] for r in swept}):
            series = sorted((r for r in swept if r["robots"] == robots), key=lambda r: r["parameter_value"])
            axis.errorbar([r["parameter_value"] for r in series], [r[key] for r in series],
                          yerr=[0 if math.isnan(r[f"{key}_ci95"]) else r[f"{key}_ci95"] for r in series],
                          marker="o", capsize=3, label=f"{robots} robots")
        axis.set_xlabel(f"{sweep.model}.{sweep.name} ({sweep.profile})")
        axis.set_ylabel(label)
    axes[0].set_ylim(-0.02, 1.02)
    axes[0].legend()
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    pyplot.close(figure)

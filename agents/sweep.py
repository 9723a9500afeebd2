"""``phmarl sweep STUDY.toml``: a grid of checkpoints x team sizes x impairment profiles x seeds.

    name = "paper_comm_study"
    mode = "fast"                       # fast: one process per cell, the team in-process (agents/fast_run.py)
                                        # full: the multi-process co-simulation over Zenoh (agents/launcher.py)
    checkpoints = ["checkpoints/robotarium_learned_heard_pairs"]
    robots = [4, 8, 12, 16]
    profiles = ["perfect", "paper"]     # built-in names or TOML files
    seeds = 10                          # seeds 0..9
    barrier_certificates = [true]       # with and/or without each robot's share of the barrier certificate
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
``summary.md`` (per checkpoint, profile, certificate and team size: the mean over seeds with a 95% interval,
Wilson's for the success rate, a proportion of robots pooled over the seeds, a percentile bootstrap over
the runs for the counts (``COUNT_COLUMNS``: mostly zero with a few runs in the thousands, where a t interval
reaches below zero), and Student's t for the other metrics; for the too-close pair-ticks also the median run and the
worst, since ten runs' mean of such a tail moves with one run, and their split by encounter, agents/encounters.py) and
plots:
``vs_team_size.png`` (travel distance, travel time, success rate against team size, one line per
profile, the paper's figures) and, with ``[parameter]``, ``vs_parameter.png``.
"""

from __future__ import annotations

from collections.abc import Callable
import csv
import json
import math
import os
import shutil
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from agents.encounters import ENCOUNTER_KEYS
from agents.scheduler import run_jobs
from agents.unsettled import STUCK_KEYS
from configuration.provenance import ProvenanceClock, read_provenance
from bus.impairment.profile_files import load_profile
from configuration import ConfigError, bounds, choices, from_mapping, project_path, to_mapping
from configuration.progress import Progress
from configuration.toml_files import parse_toml
from world.contract import WorldConfig

ROBOT_COLUMNS = ("robot", "travel_distance_m", "time_to_goal_s", "final_distance_m", "success", "end",
                 "boundary_errors", "deadline_misses", "failed")
TEAM_COLUMNS = ("success_rate", "collisions", "min_separation_m", "boundary_errors", "deadline_misses",
                "travel_distance_mean_m", "time_to_goal_mean_s", "time_to_goal_censored", "final_distance_mean_m",
                "barrier_interventions", "barrier_mean_change_m_s", "barrier_holds", *ENCOUNTER_KEYS, *STUCK_KEYS)
COUNT_COLUMNS = ("collisions", "boundary_errors", "deadline_misses", "barrier_interventions", "barrier_holds",
                 "time_to_goal_censored", *ENCOUNTER_KEYS, *STUCK_KEYS)
"""Team metrics that count events per run."""
TAIL_COLUMNS = ("collisions", "longest_too_close_s")
"""Team metrics whose median run and worst run the summary also gives (``<key>_median``, ``<key>_worst``): a few runs'
knots move a mean over ten."""
CONFIDENCE = 0.95
BOOTSTRAP_RESAMPLES = 10000
BOOTSTRAP_SEED = 0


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
    checkpoints: tuple[str, ...] = ("checkpoints/robotarium_learned_heard_pairs",)
    robots: tuple[int, ...] = field(default=(4, 8, 12, 16), metadata=bounds(1, 50, min_length=1))
    profiles: tuple[str, ...] = ("perfect", "paper")
    seeds: int = field(default=10, metadata=bounds(1, 100_000))
    first_seed: int = field(default=0, metadata=bounds(0, 10**9))
    """The runs' seeds are first_seed, first_seed + 1, ...: another range picks gains on seeds the studies do not use."""
    barrier_certificates: tuple[bool, ...] = field(default=(True,), metadata=bounds(min_length=1))
    """Run every cell with (true) and/or without (false) each robot's share of the barrier certificate."""
    workers: int = field(default=2, metadata=bounds(1, 64))
    scheduler: str = ""
    """A Dask scheduler's address (``tcp://host:8786``): its workers run the cells. Empty: local processes."""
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
    barrier_certificate: bool = True

    @property
    def key(self) -> str:
        base = f"{Path(self.checkpoint).name}_n{self.robots}_{self.profile_label}_s{self.seed}"
        return base if self.barrier_certificate else f"{base}_uncertified"


def load_study(path: Path) -> tuple[StudyConfig, str]:
    text = project_path(path).read_text()
    data = parse_toml(text, path)
    return from_mapping(StudyConfig, data), text


def _like(current, value: float):
    """``value`` as the type of the parameter it replaces (a whole number for an integer parameter)."""
    if isinstance(current, int) and not isinstance(current, bool) and float(value).is_integer():
        return int(value)
    return value


def parameter_profiles(study: StudyConfig, folder: Path) -> list[tuple[str, str, float]]:
    """(profile file, label, value) for each value of the swept parameter, written into ``folder``."""
    sweep = study.parameter
    base = load_profile(sweep.profile).as_dict()
    folder.mkdir(parents=True, exist_ok=True)
    profiles = []
    for value in sweep.values:
        models = [dict(m, **({sweep.name: _like(m.get(sweep.name), value)} if m["kind"] == sweep.model else {}))
                  for m in base["model"]]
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
    return [Cell(c, n, profile, label, seed, value, certified) for c in study.checkpoints for n in study.robots
            for profile, label, value in profiles for certified in study.barrier_certificates
            for seed in range(study.first_seed, study.first_seed + study.seeds)]


def run_cell(study: StudyConfig, cell: Cell, scratch: Path) -> dict:
    """One cell's team metrics, in this process (fast) or as a co-simulation (full)."""
    from agents.launcher import load_experiment

    overrides = {"checkpoint": cell.checkpoint, "robots": cell.robots, "profile": cell.profile, "seed": cell.seed,
                 "barrier_certificate": cell.barrier_certificate,
                 "r_comm_m": study.r_comm_m, "record": study.mode == "full", "run": f"sweep-{cell.key}"[:64].replace(".", "_")}
    world = {k: v for k, v in to_mapping(study.world).items() if k not in ("run", "n_robots", "seed")}
    config, _ = load_experiment(None, {**overrides, "world": world})
    if study.mode == "fast":
        from agents.fast_run import run_fast

        return run_fast(config)
    from agents.launcher import Launcher

    return Launcher(config, scratch / cell.key, out=open(os.devnull, "w")).run()


CELL_SETTINGS = ("mode", "r_comm_m", "world", "parameter")
"""What a cell's run depends on besides its own record (``Cell``) and its checkpoint's weights: a finished cell of
another study with the same record, the same weights and these settings is the same run."""


def weights_sha256s(study: StudyConfig) -> dict[str, str | None]:
    """checkpoint -> the SHA-256 of its weights that its checkpoint.json records (None: no record), which every cell
    records beside its metrics."""
    from controllers.robot_runtime import recorded_weights_sha256

    return {checkpoint: recorded_weights_sha256(project_path(checkpoint)) for checkpoint in study.checkpoints}


def reusable_cells(study: StudyConfig, cells: list[Cell], sources: list[Path],
                   shas: dict[str, str | None]) -> dict[str, Path]:
    """key -> the file of a finished cell in one of ``sources`` (other studies' folders) that is the run ``cells``
    would make: the same cell record, the same weights (``shas``, from ``weights_sha256s``, which the source cell must
    have recorded) and the same ``CELL_SETTINGS``. The first source that has a cell gives it."""
    ours = json.loads(json.dumps(to_mapping(study)))
    found: dict[str, Path] = {}
    for source in map(Path, sources):
        if not (source / "study.json").is_file():
            raise ConfigError(f"--reuse-cells: {source} is not a study folder (no study.json)")
        theirs = json.loads((source / "study.json").read_text())
        if any(theirs.get(key) != ours.get(key) for key in CELL_SETTINGS):
            continue
        for cell in cells:
            path = source / "cells" / f"{cell.key}.json"
            if cell.key in found or not path.is_file():
                continue
            entry = json.loads(path.read_text())
            if entry["cell"] == cell.__dict__ and shas[cell.checkpoint] is not None \
                    and entry.get("weights_sha256") == shas[cell.checkpoint]:
                found[cell.key] = path
    return found


def _cell_job(study_data: dict, cell: Cell, folder: str) -> tuple[Cell, dict, float]:
    started = time.perf_counter()
    metrics = run_cell(from_mapping(StudyConfig, study_data), cell, Path(folder) / "full_runs")
    return cell, metrics, time.perf_counter() - started


def run_study(study: StudyConfig, text: str | None, folder: Path, out: TextIO = sys.stderr, workers: int | None = None,
              command: str | None = None, reuse_from: tuple[Path, ...] = ()) -> dict:
    """Runs the study's unfinished cells and summarises them in ``folder``; ``provenance.json`` records ``command``
    (None: ``phmarl sweep`` of the study file written there), the commit, the machine, the date and the wall time.
    ``reuse_from``: other studies' folders whose identical finished cells (``reusable_cells``) are copied, not run;
    the provenance counts them by folder, with that folder's commit."""
    folder = Path(folder)
    clock = ProvenanceClock(command or f"phmarl sweep {folder / 'study.toml'}")
    (folder / "cells").mkdir(parents=True, exist_ok=True)
    if text is not None:
        (folder / "study.toml").write_text(text)
    (folder / "study.json").write_text(json.dumps(to_mapping(study), indent=2) + "\n")
    cells = cells_of(study, folder)
    todo = [c for c in cells if not (folder / "cells" / f"{c.key}.json").exists()]
    shas = weights_sha256s(study)
    reused = reusable_cells(study, todo, list(reuse_from), shas)
    for key, path in reused.items():
        shutil.copyfile(path, folder / "cells" / f"{key}.json")
    todo = [c for c in todo if c.key not in reused]
    copied = f"; {len(reused)} copied from the identical cells of other studies" if reuse_from else ""
    print(f"{study.name}: {len(cells)} cells, {len(cells) - len(todo) - len(reused)} already done, {len(todo)} to run "
          f"({study.mode} mode){copied}", file=out, flush=True)
    workers = 1 if study.mode == "full" else (workers or study.workers)
    bar = Progress(len(todo), study.name, "cell", stream=out)

    def record(cell: Cell, metrics: dict, seconds: float) -> None:
        payload = {"cell": cell.__dict__, "weights_sha256": shas[cell.checkpoint], "metrics": metrics, "seconds": seconds}
        partial = folder / "cells" / f"{cell.key}.json.partial"
        partial.write_text(json.dumps(payload) + "\n")
        partial.replace(folder / "cells" / f"{cell.key}.json")
        bar.update(1, f"{cell.key}: success {metrics['success_rate']:.2f}, {seconds:.1f} s")

    study_data = to_mapping(study)
    with bar:
        run_jobs(_cell_job, [(study_data, cell, str(folder)) for cell in todo], lambda done: record(*done),
                 study.scheduler, workers)
    summary = summarise(study, folder)
    sources = [{"folder": str(source), "commit": (read_provenance(source) or {}).get("commit"),
                "cells": sum(path.parent.parent == Path(source) for path in reused.values())} for source in reuse_from]
    clock.write(folder, cells=len(cells), cells_run=len(todo),
                **({"cells_reused": [s for s in sources if s["cells"]]} if reused else {}))
    return summary


def runs_and_mean(values: list[float | None]) -> tuple[list[float], float]:
    """The runs that have the metric (None and NaN left out) and their mean (NaN for none)."""
    values = [v for v in values if v is not None and not math.isnan(v)]
    return values, (sum(values) / len(values) if values else float("nan"))


def t_interval(values: list[float | None]) -> tuple[float, float, float]:
    """(mean, low, high): the 95% Student's t interval of the mean (scipy's quantile); NaN bounds for < 2 values."""
    from scipy.stats import t

    values, mean = runs_and_mean(values)
    if len(values) < 2:
        return mean, float("nan"), float("nan")
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (len(values) - 1))
    half = float(t.ppf(0.5 + CONFIDENCE / 2, len(values) - 1)) * sd / math.sqrt(len(values))
    return mean, mean - half, mean + half


def bootstrap_interval(values: list[float | None]) -> tuple[float, float, float]:
    """(mean, low, high): the 95% percentile bootstrap interval of the mean over the runs (BOOTSTRAP_RESAMPLES
    resamples, a fixed seed, so a summary is reproducible). It lies inside [min, max] of the runs, so a count's
    never reaches below zero; with few runs it is narrower than it should be, as percentile intervals are."""
    import numpy as np

    values, mean = runs_and_mean(values)
    if len(values) < 2:
        return mean, float("nan"), float("nan")
    runs = np.asarray(values, dtype=float)
    draws = np.random.default_rng(BOOTSTRAP_SEED).integers(0, len(runs), size=(BOOTSTRAP_RESAMPLES, len(runs)))
    low, high = np.quantile(runs[draws].mean(axis=1), [0.5 - CONFIDENCE / 2, 0.5 + CONFIDENCE / 2])
    return mean, float(low), float(high)


def median_and_worst(values: list[float | None]) -> tuple[float, float]:
    """The median run's value and the largest (NaN for no runs): a count's tail, which its mean and interval hide."""
    values, _ = runs_and_mean(values)
    return (statistics.median(values), max(values)) if values else (float("nan"), float("nan"))


def wilson_interval(successes: float, trials: int) -> tuple[float, float, float]:
    """(proportion, low, high): Wilson's 95% score interval, inside [0, 1] by construction."""
    from scipy.stats import norm

    if trials <= 0:
        return float("nan"), float("nan"), float("nan")
    z = float(norm.ppf(0.5 + CONFIDENCE / 2))
    p = successes / trials
    centre = (p + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / (1 + z * z / trials)
    return p, max(0.0, centre - half), min(1.0, centre + half)


def summarise(study: StudyConfig, folder: Path) -> dict:
    """results.csv, summary.csv, summary.md and the plots, from the finished cells."""
    cells = cells_of(study, folder)
    finished = [json.loads((folder / "cells" / f"{c.key}.json").read_text()) for c in cells
                if (folder / "cells" / f"{c.key}.json").exists()]
    with (folder / "results.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(("checkpoint", "robots", "profile", "parameter_value", "barrier_certificate", "seed", *ROBOT_COLUMNS,
                         "team_collisions"))
        for entry in finished:
            cell, metrics = entry["cell"], entry["metrics"]
            for robot in metrics["per_robot"]:
                writer.writerow((cell["checkpoint"], cell["robots"], cell["profile_label"], cell["parameter_value"],
                                 cell.get("barrier_certificate", True), cell["seed"], *(robot.get(c) for c in ROBOT_COLUMNS),
                                 metrics["collisions"]))
    groups: dict[tuple, list[dict]] = {}
    for entry in finished:
        cell = entry["cell"]
        groups.setdefault((cell["checkpoint"], cell["profile_label"], cell.get("barrier_certificate", True),
                           cell["parameter_value"], cell["robots"]), []).append(entry["metrics"])
    rows = []
    def order(key: tuple) -> tuple:  # swept values in numeric order, then the study's own profiles
        checkpoint, profile, certified, value, robots = key
        return checkpoint, value is None, 0.0 if value is None else value, profile, not certified, robots

    for (checkpoint, profile, certified, value, robots), runs in sorted(groups.items(), key=lambda kv: order(kv[0])):
        row = {"checkpoint": checkpoint, "profile": profile, "barrier_certificate": certified, "parameter_value": value,
               "robots": robots, "runs": len(runs)}
        for column in TEAM_COLUMNS:
            if column == "success_rate":
                robots_total = sum(r["robots"] for r in runs)
                estimate = wilson_interval(sum(r["success_rate"] * r["robots"] for r in runs), robots_total)
            elif column in COUNT_COLUMNS:
                estimate = bootstrap_interval([r.get(column) for r in runs])
            else:
                estimate = t_interval([r.get(column) for r in runs])
            row[column], row[f"{column}_low"], row[f"{column}_high"] = estimate
        for column in TAIL_COLUMNS:
            row[f"{column}_median"], row[f"{column}_worst"] = median_and_worst([r.get(column) for r in runs])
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


def estimate_text(row: dict, key: str, digits: int) -> str:
    """'mean [low, high]', or the mean alone without an interval, or '-'."""
    mean, low, high = row[key], row[f"{key}_low"], row[f"{key}_high"]
    if mean is None or math.isnan(mean):
        return "-"
    return f"{mean:.{digits}f}" + ("" if math.isnan(low) else f" [{low:.{digits}f}, {high:.{digits}f}]")


def median_and_worst_text(row: dict, key: str, digits: int) -> str:
    """'median / worst' of a count's runs (``<key>_median``, ``<key>_worst``), or '-'."""
    median, worst = row.get(f"{key}_median"), row.get(f"{key}_worst")
    if median is None or math.isnan(median):
        return "-"
    return f"{median:.{digits}f} / {worst:.{digits}f}"


def means_text(keys: tuple[str, ...]) -> Callable[[dict, str, int], str]:
    """A cell of the mean per run of each of ``keys``, 'a / b / ...' in their order (the row key is not used), '-' for
    one the runs did not record, and only '-' where they recorded none."""
    def text(row: dict, key: str, digits: int) -> str:
        means = [row.get(k) for k in keys]
        missing = [mean is None or math.isnan(mean) for mean in means]
        if all(missing):
            return "-"
        return " / ".join("-" if absent else f"{mean:.{digits}f}" for mean, absent in zip(means, missing))
    return text


encounters_text = means_text(ENCOUNTER_KEYS)
"""The too-close pair-ticks per run of every encounter class (agents/encounters.py), 'a / h / s / c / x'."""
stuck_text = means_text(STUCK_KEYS)
"""The robots per run that ended stuck off their goals, beside another robot, alone, held by the certificate and at a
wall (agents/unsettled.py)."""


MARKDOWN_COLUMNS = (("success rate", "success_rate", 2, estimate_text),
                    ("too-close pair-ticks", "collisions", 0, estimate_text),
                    ("too-close, median run / worst", "collisions", 0, median_and_worst_text),
                    ("too-close by encounter: at goal / head-on / same way / crossing / stalled", "too_close_at_goal", 0,
                     encounters_text),
                    ("longest too-close (s), median run / worst", "longest_too_close_s", 1, median_and_worst_text),
                    ("min separation (m)", "min_separation_m", 3, estimate_text),
                    ("time to goal, censored (s)", "time_to_goal_mean_s", 1, estimate_text),
                    ("robots never settled", "time_to_goal_censored", 1, estimate_text),
                    ("of them stuck: beside a robot / alone / held by the certificate / at a wall", "robots_stuck_beside_a_robot", 1,
                     stuck_text),
                    ("travel distance (m)", "travel_distance_mean_m", 2, estimate_text),
                    ("certificate interventions", "barrier_interventions", 0, estimate_text),
                    ("mean change (m/s)", "barrier_mean_change_m_s", 3, estimate_text))
"""The summary's columns: header, row key, digits, and how the cell is written."""


def markdown_table(rows: list[dict]) -> str:
    swept = any(row["parameter_value"] is not None for row in rows)
    head = ["controller", "profile", *(["value"] if swept else []), "certificate", "robots", "runs",
            *(c[0] for c in MARKDOWN_COLUMNS)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in rows:
        value = [] if not swept else ["-" if row["parameter_value"] is None else f"{row['parameter_value']:g}"]
        cells = [Path(row["checkpoint"]).name, row["profile"], *value, "on" if row.get("barrier_certificate", True) else "off",
                 str(row["robots"]), str(row["runs"]), *(text(row, key, digits) for _, key, digits, text in MARKDOWN_COLUMNS)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


PLOT_PANELS = (("success_rate", "success rate"), ("collisions", "too-close pair-ticks per run"),
               ("min_separation_m", "min separation (m)"), ("time_to_goal_mean_s", "time to goal, censored (s)"),
               ("travel_distance_mean_m", "travel distance (m)"), ("barrier_interventions", "certificate interventions"))


def _series_label(row: dict, several_checkpoints: bool, swept: bool = False) -> str:
    """A line's name: the profile (or, along a swept parameter, the team size) and the certificate."""
    label = f"{row['robots']} robots" if swept else row["profile"]
    label += "" if row.get("barrier_certificate", True) else ", no certificate"
    return f"{label} ({Path(row['checkpoint']).name})" if several_checkpoints else label


INTERVAL_NAMES = {"success_rate": "bars: 95% Wilson interval (robots pooled)",
                  **{key: "bars: 95% bootstrap interval over runs" for key in COUNT_COLUMNS}}


LINE_STYLES = ("-", "--", ":", "-.")


def _series_styles(series: dict[str, list[dict]], line_of) -> dict[str, dict]:
    """Each line's colour, line style and marker, the same in every panel. One controller: a colour per line. Several:
    a colour per controller, a line style per ``line_of(row)`` (the profile, or the team size along a parameter), and
    an open square for the runs without the certificate, so that no two lines look alike however many there are."""
    firsts = {name: rows[0] for name, rows in series.items()}
    controllers = list(dict.fromkeys(row["checkpoint"] for row in firsts.values()))
    if len(controllers) == 1:
        return {name: {"color": f"C{i % 10}", "marker": "o"} for i, name in enumerate(series)}
    lines = list(dict.fromkeys(line_of(row) for row in firsts.values()))
    return {name: {"color": f"C{controllers.index(row['checkpoint']) % 10}",
                   "linestyle": LINE_STYLES[lines.index(line_of(row)) % len(LINE_STYLES)],
                   **({"marker": "o"} if row.get("barrier_certificate", True) else {"marker": "s", "fillstyle": "none"})}
            for name, row in firsts.items()}


def _plot_panels(series: dict[str, list[dict]], x_key: str, x_label: str, path: Path, title: str,
                 line_of=lambda row: row["profile"]) -> None:
    """One panel per PLOT_PANELS metric, one line per series (styled by ``_series_styles``), asymmetric 95% error
    bars."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot

    figure, axes = pyplot.subplots(2, 3, figsize=(14, 7))
    styles = _series_styles(series, line_of)
    for axis, (key, label) in zip(axes.ravel(), PLOT_PANELS):
        for name, rows in series.items():
            rows = [r for r in rows if r[key] is not None and not math.isnan(r[key])]
            if not rows:
                continue
            means = [r[key] for r in rows]
            errors = [[0 if math.isnan(r[f"{key}_low"]) else max(0.0, r[key] - r[f"{key}_low"]) for r in rows],
                      [0 if math.isnan(r[f"{key}_high"]) else max(0.0, r[f"{key}_high"] - r[key]) for r in rows]]
            axis.errorbar([r[x_key] for r in rows], means, yerr=errors, capsize=3, label=name, **styles[name])
        axis.set_xlabel(x_label)
        axis.set_ylabel(label)
        axis.set_title(INTERVAL_NAMES.get(key, "bars: 95% t interval over runs"), fontsize=8)
    axes[0, 0].set_ylim(-0.02, 1.02)
    axes[0, 0].legend(fontsize=8)
    runs = sorted({r["runs"] for rows in series.values() for r in rows})
    if runs:
        n_text = f"n = {runs[0]} runs per point" if len(runs) == 1 else f"n = {runs[0]}..{runs[-1]} runs per point"
        figure.suptitle(f"{title}: mean and 95% interval, {n_text}")
    else:
        figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    pyplot.close(figure)


def plot_vs_team_size(rows: list[dict], path: Path, title: str) -> None:
    plain = [r for r in rows if r["parameter_value"] is None]
    several = len({r["checkpoint"] for r in plain}) > 1
    series: dict[str, list[dict]] = {}
    for row in sorted(plain, key=lambda r: r["robots"]):
        series.setdefault(_series_label(row, several), []).append(row)
    _plot_panels(series, "robots", "robots", path, title)


def plot_vs_parameter(rows: list[dict], path: Path, sweep: ParameterSweep) -> None:
    swept = [r for r in rows if r["parameter_value"] is not None]
    several = len({r["checkpoint"] for r in swept}) > 1
    series: dict[str, list[dict]] = {}
    for row in sorted(swept, key=lambda r: r["parameter_value"]):
        series.setdefault(_series_label(row, several, swept=True), []).append(row)
    _plot_panels(series, "parameter_value", f"{sweep.model}.{sweep.name} ({sweep.profile})", path,
                 f"{sweep.profile} with {sweep.model}.{sweep.name} swept", line_of=lambda row: row["robots"])

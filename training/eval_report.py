"""``phmarl eval``: a checkpoint on its scenario at several team sizes, as a table, a JSON object and a plot."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TextIO

import torch

from configuration.provenance import ProvenanceClock
from controllers.checkpoint import CheckpointError, load_checkpoint
from training.evaluation import RBAR_DEFINITION, evaluate
from training.loop import is_run_checkpoint_name
from controllers.robot_runtime import GOAL_REACHED_M
from world.scenarios import SCENARIOS

EVAL_SEED = 20_251_212


def checkpoint_scenario(config: dict, path: Path) -> str:
    if isinstance(config.get("scenario"), str):  # a transferred checkpoint names the scenario it is for
        return config["scenario"]
    try:
        name = config["train"]["scenario"]["name"]
    except (KeyError, TypeError):
        raise CheckpointError(f"{path}: its checkpoint.json names no training scenario (config.train.scenario.name); "
                              f"pass --scenario") from None
    return name


def default_eval_folder(path: Path, scenario: str | None, mask_neighbours: bool, flat_pair_energy: bool) -> Path:
    """``runs/eval/<name>``, where the name says which checkpoint and which evaluation: a run's ``checkpoints/latest``
    (or ``best``, ``step_<step>``) is named after the run, so that two runs' evaluations never overwrite each other, and the scenario,
    masking and flat pair energy are part of the name."""
    path = Path(path).resolve()
    in_a_run = path.parent.name == "checkpoints" and is_run_checkpoint_name(path.name)
    name = f"{path.parent.parent.name}_{path.name}" if in_a_run else path.name
    parts = [name, *([scenario] if scenario else []), *(["masked"] if mask_neighbours else []),
             *(["flat_pair_energy"] if flat_pair_energy else [])]
    return Path("runs") / "eval" / "_".join(parts)


def evaluate_checkpoint(path: Path, robots: list[int], episodes: int, seed: int = EVAL_SEED, scenario: str | None = None,
                        out_dir: Path | None = None, out: TextIO = sys.stdout, mask_neighbours: bool = False,
                        flat_pair_energy: bool = False) -> dict:
    """``flat_pair_energy``: the learned pair energy's last layer zeroed (phi constant, so it pushes nobody), every
    other weight and every neighbour kept: what the policy does without its learned inter-robot energy."""
    command = " ".join(["phmarl eval", str(path), "--robots", ",".join(map(str, robots)), "--episodes", str(episodes),
                        *([] if seed == EVAL_SEED else ["--seed", str(seed)]), *(["--scenario", scenario] if scenario else []),
                        *(["--mask-neighbours"] if mask_neighbours else []), *(["--flat-pair-energy"] if flat_pair_energy else [])])
    clock = ProvenanceClock(command if out_dir is None else f"{command} --out {out_dir}")
    checkpoint = load_checkpoint(path)
    if flat_pair_energy:
        pair_energy = getattr(checkpoint.actor.mean, "pair_energy", None)
        if pair_energy is None:
            raise ValueError(f"--flat-pair-energy: {path} has no learned pair energy (architecture.pair_energy)")
        with torch.no_grad():
            pair_energy.layers[-1].weight.zero_()
    scenario_asked = scenario
    scenario = scenario or checkpoint_scenario(checkpoint.config, path)
    if scenario not in SCENARIOS:
        raise ValueError(f"--scenario: {scenario!r} is not one of {', '.join(sorted(SCENARIOS))}")
    if checkpoint.architecture.n_robots is not None and robots != [checkpoint.architecture.n_robots]:
        raise ValueError(f"--robots: kind {checkpoint.architecture.kind!r} runs only its training team size "
                         f"{checkpoint.architecture.n_robots}")
    r_comm_m = checkpoint.config.get("deployment", {}).get("r_comm_m")
    print(f"{path}: {checkpoint.architecture.kind} on {scenario}, {episodes} episodes per team size, mean action"
          + (", every neighbour masked out" if mask_neighbours else "")
          + (", the pair energy flat" if flat_pair_energy else "")
          + ("" if r_comm_m is None else f", r_comm {r_comm_m} m (the checkpoint's deployment radius)"), file=out)
    print(RBAR_DEFINITION, file=out)
    print(f"success: robots on their goal at the end (navigation: within {GOAL_REACHED_M} m of their own); "
          f"collisions: contacts begun per episode; overlaps: overlap pair-steps per episode; time to goal: censored at "
          f"the episode's length (s of the scenario's time); goals near: of the overlaps, those of pairs whose goals lie "
          f"nearer than two robot radii, which a team settled on its goals cannot avoid", file=out)
    print(f"{'robots':>6} {'R-bar mean':>11} {'R-bar std':>10} {'success':>8} {'team ok':>8} {'collisions':>10} "
          f"{'overlaps':>9} {'goals near':>10} {'final d (m)':>11} {'time (s)':>9}", file=out)
    results = []
    for n in robots:
        result = evaluate(checkpoint.actor, scenario, n, episodes, seed=seed + n, r_comm_m=r_comm_m,
                          mask_neighbours=mask_neighbours)
        results.append(result.as_dict())
        print(f"{n:>6} {result.rbar_mean:>11.2f} {result.rbar_std:>10.2f} {_cell(result.success_rate, 8)} "
              f"{_cell(result.team_success_rate, 8)} {result.collisions:>10.2f} {result.overlap_pair_steps:>9.1f} "
              f"{_cell(result.overlap_pair_steps_goals_overlapping, 10, 1)} {_cell(result.final_distance_mean_m, 11)} "
              f"{_cell(result.time_to_goal_mean_s, 9)}", file=out, flush=True)
    report = {"checkpoint": str(path), "scenario": scenario, "rbar_definition": RBAR_DEFINITION, "seed": seed,
              "r_comm_m": r_comm_m, "mask_neighbours": mask_neighbours, "flat_pair_energy": flat_pair_energy,
              "results": results}
    out_dir = Path(out_dir) if out_dir is not None else default_eval_folder(path, scenario_asked, mask_neighbours,
                                                                                           flat_pair_energy)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "eval.json").write_text(json.dumps(report, indent=2) + "\n")
    plot_evaluation(results, out_dir / "eval.png", f"{Path(path).name} ({scenario})")
    clock.write(out_dir)
    report["plot"] = str(out_dir / "eval.png")
    print(f"wrote {out_dir / 'eval.json'} and {out_dir / 'eval.png'}", file=out)
    return report


def _cell(value: float | None, width: int, decimals: int = 3) -> str:
    return f"{'-':>{width}}" if value is None else f"{value:>{width}.{decimals}f}"


def plot_evaluation(results: list[dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot

    robots = [r["robots"] for r in results]
    figure, (left, middle, right) = pyplot.subplots(1, 3, figsize=(12, 3.4))
    left.errorbar(robots, [r["rbar_mean"] for r in results], yerr=[r["rbar_std"] for r in results], marker="o", capsize=3)
    left.set_ylabel("R-bar (mean, std)")
    middle.plot(robots, [r["success_rate"] if r["success_rate"] is not None else float("nan") for r in results],
                marker="o", color="tab:green")
    middle.set_ylim(-0.02, 1.02)
    middle.set_ylabel("success rate")
    right.plot(robots, [r["collisions"] for r in results], marker="o", color="tab:red")
    right.set_ylabel("collisions per episode")
    for axis in (left, middle, right):
        axis.set_xlabel("robots")
        axis.set_xticks(robots)
    figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    pyplot.close(figure)

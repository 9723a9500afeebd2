"""Whether a policy gets its robot round a neighbour resting on its goal in its path, and a team out of a knot, deployed.

    .venv/bin/python benchmarks/way_round.py [--checkpoint DIR ...] [--out RUN_DIR]

The meeting behind the learned teams' deployed jams and misses at n = 16 (docs/findings/keeping-apart.md, "What the
knots are", "Gripping discs in training"), alone: robot 1 rests on its goal at (0, offset), robot 0 starts at
(-0.8, 0) heading along x to its goal at (0.8, 0). Offsets 0, 0.03 and 0.06 m, robot 1 facing along the path or
across it; fast mode, PyBullet, perfect messages, 1800 ticks of 0.033 s (59.4 s), without and behind the barrier
certificate. Each checkpoint runs as the studies run it (its own observed point, time scale and graph).
And the knot: ``SWAP_ROBOTS`` robots evenly on a circle of radius 0.5 m (a robot at angle 0.1 rad off the x axis, so
that no start is exactly mirrored through a wall's axis), each heading for the point opposite, all meeting at the
centre: the antipodal swap of the collision-avoidance literature, in which a reciprocal controller deadlocks.
Printed per case: how robot 0 ends (agents/unsettled.py's ends) and its time to goal, how far robot 1 gave way (its
farthest from its start), the minimum separation, the too-close pair-ticks (< 0.135 m: the Robotarium's) and the longest
stretch too close; for the knot, how many robots settle and the team's censored mean time to goal.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents.fast_run import run_fast  # noqa: E402
from agents.launcher import load_experiment  # noqa: E402
from configuration.benchmark_record import BenchmarkRecord, add_out_argument  # noqa: E402

OFFSETS_M = (0.0, 0.03, 0.06)
HEADINGS = {"along": 0.0, "across": math.pi / 2}
TICKS = 1800
SWAP_ROBOTS = (4, 6, 8)
SWAP_RADIUS_M = 0.5
DEFAULT_CHECKPOINTS = (Path("checkpoints/robotarium_learned_avoidance"), Path("checkpoints/pd_separation"))

EXPERIMENT = """
checkpoint = "{checkpoint}"
robots = 2
profile = "perfect"
barrier_certificate = {certificate}
[world]
backend = "pybullet"
ticks = {ticks}
starts = [-0.8, 0.0, 0.0, 0.0, {offset}, {heading}]
goals = [0.8, 0.0, 0.0, {offset}]
"""
SWAP = """
checkpoint = "{checkpoint}"
robots = {robots}
profile = "perfect"
barrier_certificate = {certificate}
[world]
backend = "pybullet"
ticks = {ticks}
starts = {starts}
goals = {goals}
"""


def way_round(checkpoint: Path, offset_m: float, heading_rad: float, certificate: bool,
              folder: Path) -> tuple[dict, float]:
    """The fast run's metrics of the meeting, and how far robot 1 gave way (its farthest from its start, m)."""
    experiment = folder / "way_round.toml"
    experiment.write_text(EXPERIMENT.format(checkpoint=checkpoint.resolve(), certificate=str(certificate).lower(),
                                            ticks=TICKS, offset=offset_m, heading=heading_rad))
    poses: list[np.ndarray] = []
    metrics = run_fast(load_experiment(experiment, {})[0], pose_log=poses)
    rester = np.array([pose[1, :2] for pose in poses])
    return metrics, float(np.linalg.norm(rester - rester[0], axis=1).max())


def swap(checkpoint: Path, robots: int, certificate: bool, folder: Path) -> dict:
    """The fast run's metrics of ``robots`` robots swapping through the centre, each facing its goal."""
    angles = 0.1 + 2 * math.pi * np.arange(robots) / robots
    starts = np.column_stack([SWAP_RADIUS_M * np.cos(angles), SWAP_RADIUS_M * np.sin(angles), angles + math.pi])
    experiment = folder / "swap.toml"
    experiment.write_text(SWAP.format(checkpoint=checkpoint.resolve(), robots=robots, certificate=str(certificate).lower(),
                                      ticks=TICKS, starts=np.round(starts, 6).ravel().tolist(),
                                      goals=np.round(-starts[:, :2], 6).ravel().tolist()))
    return run_fast(load_experiment(experiment, {})[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, nargs="+", default=list(DEFAULT_CHECKPOINTS))
    add_out_argument(parser)
    args = parser.parse_args()
    record = BenchmarkRecord.from_arguments(__file__, __doc__, args.out)
    table = record.table("Robot 0 crossing to a goal past robot 1, resting on its own in the way (PyBullet, 59.4 s)",
                         ["checkpoint", "certificate", "offset (m)", "robot 1 facing", "robot 0 ends", "time to goal (s)",
                          "robot 1 gave way (m)", "min separation (m)", "too-close pair-ticks", "longest too close (s)"])
    with tempfile.TemporaryDirectory() as scratch:
        for checkpoint in args.checkpoint:
            for certificate in (False, True):
                for offset in OFFSETS_M:
                    for facing, heading in HEADINGS.items():
                        metrics, gave_way_m = way_round(checkpoint, offset, heading, certificate, Path(scratch))
                        mover = metrics["per_robot"][0]
                        arrived = mover["time_to_goal_s"]
                        table.row(str(checkpoint), "on" if certificate else "off", f"{offset:.2f}", facing, mover["end"],
                                  "-" if arrived is None else f"{arrived:.1f}", f"{gave_way_m:.3f}",
                                  f"{metrics['min_separation_m']:.3f}", str(metrics["collisions"]),
                                  f"{metrics['longest_too_close_s']:.1f}")
    knot = record.table(f"Robots swapping through the centre from a circle of radius {SWAP_RADIUS_M} m (PyBullet, 59.4 s)",
                        ["checkpoint", "certificate", "robots", "settled", "time to goal, censored (s)", "min separation (m)",
                         "too-close pair-ticks", "longest too close (s)"])
    with tempfile.TemporaryDirectory() as scratch:
        for checkpoint in args.checkpoint:
            for certificate in (False, True):
                for robots in SWAP_ROBOTS:
                    metrics = swap(checkpoint, robots, certificate, Path(scratch))
                    settled = sum(r["end"] == "settled" for r in metrics["per_robot"])
                    knot.row(str(checkpoint), "on" if certificate else "off", str(robots), f"{settled}/{robots}",
                             f"{metrics['time_to_goal_mean_s']:.1f}", f"{metrics['min_separation_m']:.3f}",
                             str(metrics["collisions"]), f"{metrics['longest_too_close_s']:.1f}")
    record.finish()


if __name__ == "__main__":
    main()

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

def deployed(checkpoint: Path, starts: np.ndarray, goals: np.ndarray, certificate: bool,
             pose_log: list[np.ndarray] | None = None) -> dict:
    """The fast run's metrics of ``checkpoint``'s team from ``starts`` (n, 3) to ``goals`` (n, 2), perfect messages,
    PyBullet, ``TICKS`` ticks; the poses of every tick appended to ``pose_log`` when one is given."""
    robots = len(starts)
    world = {"backend": "pybullet", "ticks": TICKS, "n_robots": robots, "starts": np.ravel(starts).tolist(),
             "goals": np.ravel(goals).tolist()}
    config, _ = load_experiment(None, {"checkpoint": str(checkpoint), "robots": robots, "profile": "perfect",
                                       "barrier_certificate": certificate, "world": world})
    return run_fast(config, pose_log=pose_log)


def way_round(checkpoint: Path, offset_m: float, heading_rad: float, certificate: bool) -> tuple[dict, float]:
    """The fast run's metrics of the meeting, and how far robot 1 gave way (its farthest from its start, m)."""
    poses: list[np.ndarray] = []
    metrics = deployed(checkpoint, np.array([[-0.8, 0.0, 0.0], [0.0, offset_m, heading_rad]]),
                       np.array([[0.8, 0.0], [0.0, offset_m]]), certificate, poses)
    rester = np.array([pose[1, :2] for pose in poses])
    return metrics, float(np.linalg.norm(rester - rester[0], axis=1).max())


def swap(checkpoint: Path, robots: int, certificate: bool) -> dict:
    """The fast run's metrics of ``robots`` robots swapping through the centre, each facing its goal."""
    angles = 0.1 + 2 * math.pi * np.arange(robots) / robots
    starts = np.column_stack([SWAP_RADIUS_M * np.cos(angles), SWAP_RADIUS_M * np.sin(angles), angles + math.pi])
    return deployed(checkpoint, starts, -starts[:, :2], certificate)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, nargs="+", default=list(DEFAULT_CHECKPOINTS))
    add_out_argument(parser)
    args = parser.parse_args()
    record = BenchmarkRecord.from_arguments(__file__, __doc__, args.out)
    table = record.table("Robot 0 crossing to a goal past robot 1, resting on its own in the way (PyBullet, 59.4 s)",
                         ["checkpoint", "certificate", "offset (m)", "robot 1 facing", "robot 0 ends", "time to goal (s)",
                          "robot 1 gave way (m)", "min separation (m)", "too-close pair-ticks", "longest too close (s)"])
    for checkpoint in args.checkpoint:
        for certificate in (False, True):
            for offset in OFFSETS_M:
                for facing, heading in HEADINGS.items():
                    metrics, gave_way_m = way_round(checkpoint, offset, heading, certificate)
                    mover = metrics["per_robot"][0]
                    arrived = mover["time_to_goal_s"]
                    table.row(str(checkpoint), "on" if certificate else "off", f"{offset:.2f}", facing, mover["end"],
                              "-" if arrived is None else f"{arrived:.1f}", f"{gave_way_m:.3f}",
                              f"{metrics['min_separation_m']:.3f}", str(metrics["collisions"]),
                              f"{metrics['longest_too_close_s']:.1f}")
    knot = record.table(f"Robots swapping through the centre from a circle of radius {SWAP_RADIUS_M} m (PyBullet, 59.4 s)",
                        ["checkpoint", "certificate", "robots", "settled", "time to goal, censored (s)", "min separation (m)",
                         "too-close pair-ticks", "longest too close (s)"])
    for checkpoint in args.checkpoint:
        for certificate in (False, True):
            for robots in SWAP_ROBOTS:
                metrics = swap(checkpoint, robots, certificate)
                settled = sum(r["end"] == "settled" for r in metrics["per_robot"])
                knot.row(str(checkpoint), "on" if certificate else "off", str(robots), f"{settled}/{robots}",
                         f"{metrics['time_to_goal_mean_s']:.1f}", f"{metrics['min_separation_m']:.3f}",
                         str(metrics["collisions"]), f"{metrics['longest_too_close_s']:.1f}")
    record.finish()


if __name__ == "__main__":
    main()

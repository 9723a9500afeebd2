"""How hard a lone robot is pulled to its goal: a checkpoint's mean action against the distance to the goal.

For each checkpoint given, a robot alone (no neighbour), at rest, at distance d from its goal along x, in the policy's
own units (the checkpoint's length scale applies): the mean action (the squashed force, in N for the shipped
double-integrator scenarios), split into the part along the goal direction (the pull) and the part across it (the
turn that J's skew part gives dH/dq). A strong pull near the goal is what makes a team settle fast; a large turn makes
a robot curve on its way. The classical PD is the reference: its pull is k_p d, squashed.

Usage: python benchmarks/goal_force_profile.py CHECKPOINT [CHECKPOINT ...] [--out RUN_DIR]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from configuration.benchmark_record import BenchmarkRecord, add_out_argument  # noqa: E402
from controllers.architecture import STATE_BASE_DIM  # noqa: E402
from controllers.checkpoint import load_checkpoint  # noqa: E402

DISTANCES_M = (0.02, 0.05, 0.075, 0.1, 0.15, 0.2, 0.3, 0.5, 0.8, 1.2)


def goal_force_profile(checkpoint: Path) -> list[tuple[float, float, float]]:
    """(d, pull towards the goal, turn across it) of the mean action of a lone robot at rest, d m from its goal."""
    actor = load_checkpoint(checkpoint).actor
    states = torch.zeros(len(DISTANCES_M), 1, STATE_BASE_DIM + actor.architecture.n_extra)
    states[:, 0, 0] = torch.tensor(DISTANCES_M)  # q = (d, 0), p = 0, goal at the origin
    with torch.no_grad():
        action = actor(states, torch.ones(len(DISTANCES_M), 1, 1, dtype=torch.bool), deterministic=True).action
    return [(d, -float(a[0]), float(a[1])) for d, a in zip(DISTANCES_M, action[:, 0, :])]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", type=Path, nargs="+")
    add_out_argument(parser)
    args = parser.parse_args()
    record = BenchmarkRecord.from_arguments(__file__, __doc__, args.out)
    table = record.table("Mean action of a lone robot at rest, d m from its goal: pull along / turn across the goal "
                         "direction (N)", ["checkpoint", *(f"{d:g} m" for d in DISTANCES_M)])
    for checkpoint in args.checkpoints:
        profile = goal_force_profile(checkpoint)
        table.row(str(checkpoint), *(f"{pull:+.2f} / {turn:+.2f}" for _, pull, turn in profile))
    record.finish()


if __name__ == "__main__":
    main()

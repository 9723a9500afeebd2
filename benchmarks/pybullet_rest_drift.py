"""How far PyBullet's robots creep when told to stand still, and what the physics costs, by solver iterations.

    .venv/bin/python benchmarks/pybullet_rest_drift.py [--iterations 10,20,30,50,100] [--out RUN_DIR]

Eight robots at rest for 900 ticks (29.7 s): the largest distance a robot moved, and the wall time of
those ticks (physics only). The world uses world/pybullet_world.SOLVER_ITERATIONS.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from configuration.benchmark_record import BenchmarkRecord, add_out_argument  # noqa: E402
from world import pybullet_world  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", default="10,20,30,50,100")
    parser.add_argument("--ticks", type=int, default=900)
    add_out_argument(parser)
    args = parser.parse_args()
    record = BenchmarkRecord.from_arguments(__file__, __doc__, args.out)
    starts = np.column_stack([np.linspace(-1.2, 1.2, 8), np.zeros(8), np.linspace(-3.0, 3.0, 8)])
    table = record.table(f"Eight robots told to stand still for {args.ticks} ticks",
                         ["solver iterations", "largest creep at rest (m)", "s per 900 ticks, 8 robots"])
    for iterations in (int(x) for x in args.iterations.split(",")):
        world = pybullet_world.PyBulletWorld(8)
        world.client.setPhysicsEngineParameter(numSolverIterations=iterations)
        start = world.reset(starts).poses
        began = time.perf_counter()
        for _ in range(args.ticks):
            step = world.step(np.zeros((8, 2)))
        seconds = (time.perf_counter() - began) * 900 / args.ticks
        creep = float(np.linalg.norm(step.poses[:, :2] - start[:, :2], axis=1).max())
        world.close()
        table.row(iterations, f"{creep:.4f}", f"{seconds:.2f}")
    table.note(f"The world uses {pybullet_world.SOLVER_ITERATIONS} iterations (world/pybullet_world.SOLVER_ITERATIONS).")
    record.finish()


if __name__ == "__main__":
    main()

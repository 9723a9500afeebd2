"""World stepping speed on this machine (issue: the PyBullet world).

Prints, with the machine it ran on, for 4, 16 and 50 robots on both backends: control steps per
second (one step = one 0.033 s control period; PyBullet runs 8 physics substeps in it) and the
real-time factor (simulated seconds per wall-clock second). Robots drive random arcs within the
wheel limits. Target: PyBullet at 16 robots at least 10x real time.

Usage: python benchmarks/world_step.py [--steps 300] [--out RUN_DIR]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from configuration.benchmark_record import BenchmarkRecord, add_out_argument  # noqa: E402
from world.contract import separated_points  # noqa: E402
from world.gternal import CONTROL_PERIOD_S, scale_to_wheel_limit  # noqa: E402
from world.kinematic import KinematicWorld  # noqa: E402
from world.pybullet_world import PyBulletWorld  # noqa: E402


def measure(world, n: int, steps: int) -> float:
    rng = np.random.default_rng(0)
    positions = separated_points(rng, n, (1.4, 0.8), 0.16)
    world.reset(np.column_stack([positions, rng.uniform(-np.pi, np.pi, n)]))
    commands = scale_to_wheel_limit(np.column_stack([rng.uniform(0, 0.1, n), rng.uniform(-1, 1, n)]))
    started = time.perf_counter()
    for k in range(steps):
        if k % 30 == 0:
            commands = scale_to_wheel_limit(np.column_stack([rng.uniform(0, 0.1, n), rng.uniform(-1, 1, n)]))
        world.step(commands)
    return steps / (time.perf_counter() - started)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300)
    add_out_argument(parser)
    args = parser.parse_args()
    record = BenchmarkRecord.from_arguments(__file__, __doc__, args.out)
    table = record.table(f"Control steps of {CONTROL_PERIOD_S:.3f} s per second of wall time, robots on random arcs, "
                         f"{args.steps} steps", ["backend", "robots", "steps/s", "real-time factor"])
    for backend in ("kinematic", "pybullet"):
        for n in (4, 16, 50):
            world = KinematicWorld(n) if backend == "kinematic" else PyBulletWorld(n)
            rate = measure(world, n, args.steps)
            world.close()
            table.row(backend, n, f"{rate:.0f}", f"{rate * CONTROL_PERIOD_S:.1f}x")
    table.note("Target: PyBullet at 16 robots at least 10x real time.")
    record.finish()

if __name__ == "__main__":
    main()

"""Time per call of the barrier-certificate filter (issue: the Robotarium bridge).

Prints, with the machine it ran on, for 4, 8, 16 and 20 robots and both solvers (casadi/DAQP in the
testbed, cvxopt inside Robotarium packages): the median and 95th percentile of one
``filter_commands`` call (constraints, QP, mapping back, wheel scaling), measured along hostile runs
(``robotarium_bridge.stress``: robots driven at each other and at the walls, so constraints are active).
Target: under 5 ms at 20 robots in the package (cvxopt).

Usage: python benchmarks/barrier_qp.py [--runs 3] [--ticks 200]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from configuration.machine import describe_machine  # noqa: E402
from robotarium_bridge.stress import hostile_run  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="hostile runs per team size and solver")
    parser.add_argument("--ticks", type=int, default=200, help="filter calls per run")
    args = parser.parse_args()
    print(f"machine: {describe_machine()}")
    print(f"{'solver':>8} {'robots':>6} {'median ms':>10} {'p95 ms':>8} {'calls':>6}")
    for solver in ("casadi", "cvxopt"):
        for n in (4, 8, 16, 20):
            seconds = np.concatenate([hostile_run(seed, n, args.ticks, solver=solver).filter_seconds
                                      for seed in range(args.runs)])
            print(f"{solver:>8} {n:>6} {np.median(seconds) * 1e3:>10.2f} {np.percentile(seconds, 95) * 1e3:>8.2f} "
                  f"{len(seconds):>6}", flush=True)


if __name__ == "__main__":
    main()

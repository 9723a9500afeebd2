"""Time per call of the barrier-certificate filter (issue: the Robotarium bridge).

Prints, with the machine it ran on, for 4, 8, 16 and 20 robots and both solvers (casadi/DAQP in the
testbed, cvxopt inside Robotarium packages): the median and 95th percentile of one
``filter_commands`` call (constraints, QP, mapping back, wheel scaling), measured along hostile runs
(``robotarium_bridge.stress``: robots driven at each other and at the walls, so constraints are active).
Target: under 5 ms at 20 robots in the package (cvxopt).

Usage: python benchmarks/barrier_qp.py [--runs 3] [--ticks 200] [--out RUN_DIR]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from configuration.benchmark_record import BenchmarkRecord, add_out_argument  # noqa: E402
from robotarium_bridge.stress import hostile_run  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="hostile runs per team size and solver")
    parser.add_argument("--ticks", type=int, default=200, help="filter calls per run")
    add_out_argument(parser)
    args = parser.parse_args()
    record = BenchmarkRecord.from_arguments(__file__, __doc__, args.out)
    table = record.table(f"One filter_commands call along hostile runs ({args.runs} runs of {args.ticks} calls)",
                         ["solver", "robots", "median ms", "p95 ms", "calls"])
    for solver in ("casadi", "cvxopt"):
        for n in (4, 8, 16, 20):
            seconds = np.concatenate([hostile_run(seed, n, args.ticks, solver=solver).filter_seconds
                                      for seed in range(args.runs)])
            table.row(solver, n, f"{np.median(seconds) * 1e3:.2f}", f"{np.percentile(seconds, 95) * 1e3:.2f}", len(seconds))
    table.note("Target: under 5 ms at 20 robots in the package (cvxopt).")
    record.finish()


if __name__ == "__main__":
    main()

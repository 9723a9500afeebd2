"""Robotarium packages of the shipped policy, rehearsed as the servers would run them.

Prints, with the machine and the Python it ran on, for n = 4, 8, 12, 16, 20 robots with the `paper`
impairment profile and 10 random goal sets (seeds 0..9; the stand-in's charger slots and waypoints
seeded alike): how many packages the stand-in accepts, the total too-close pairs, boundary errors and
actuator overruns, the success rate (robots within 0.075 m of their goals at the end) as mean and
range, and the initialization's iterations (the drive from the charger slots), mean and maximum.
Every package runs in the server-like environment (robotarium_bridge/server_env.py: Python 3.10 with
the servers' libraries) against the stand-in of the real V2 simulator. Target: every package
accepted, zero errors everywhere, success >= 0.95 at every size.

Usage: python benchmarks/robotarium_rehearsal.py [--seeds 10] [--robots 4 8 12 16 20] [--checkpoint DIR] [--workers 2] [--out RUN_DIR]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from configuration.benchmark_record import BenchmarkRecord, add_out_argument  # noqa: E402
from configuration.progress import Progress  # noqa: E402
from robotarium_bridge.export import export_package  # noqa: E402
from robotarium_bridge.rehearse import rehearse_package  # noqa: E402
from robotarium_bridge.server_env import server_environment  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--checkpoint", type=Path, default=Path("checkpoints/robotarium_learned_heard_pairs"))
    parser.add_argument("--profile", default="paper")
    parser.add_argument("--robots", type=int, nargs="*", default=[4, 8, 12, 16, 20])
    parser.add_argument("--workers", type=int, default=2, help="packages rehearsed at once (each its own process)")
    add_out_argument(parser)
    args = parser.parse_args()
    record = BenchmarkRecord.from_arguments(__file__, __doc__, args.out)
    table = record.table(f"Packages of {args.checkpoint}, profile {args.profile}, {args.seeds} goal sets per team size, "
                         f"rehearsed in {server_environment().note}",
                         ["robots", "accepted", "too close", "outside", "actuator", "success mean", "min..max",
                          "init mean", "init max", "python", "elapsed s"])
    started = time.monotonic()
    bar = Progress(args.seeds * len(args.robots), "rehearsals", "package", interval_s=30.0)

    def rehearse(job: tuple[int, Path]) -> dict:
        report = rehearse_package(job[1], seed=job[0])
        bar.update(1, f"{job[1].name}: {'accepted' if report.get('accepted') else 'REJECTED'}")
        return report

    for n in args.robots:
        with tempfile.TemporaryDirectory() as work:
            packages = [export_package(args.checkpoint, n, Path(work) / f"n{n}_s{seed}", profile=args.profile,
                                       seed=seed).with_suffix("") for seed in range(args.seeds)]
            with ThreadPoolExecutor(args.workers) as pool:
                reports = list(pool.map(rehearse, enumerate(packages)))
        failed = [r["error"].strip().splitlines()[-1] for r in reports if "error" in r]
        success = [r.get("success_rate", 0.0) for r in reports]
        initialization = [r.get("initialization_iterations", 0) for r in reports]
        pythons = sorted({r.get("python", "?") for r in reports})
        table.row(n, f"{sum(bool(r.get('accepted')) for r in reports)}/{len(reports)}",
                  sum(r.get("robots_too_close", 0) for r in reports),
                  sum(r.get("robots_outside_boundaries", 0) for r in reports),
                  sum(r.get("exceeded_actuator_limits", 0) for r in reports), f"{sum(success) / len(success):.2f}",
                  f"{min(success):.2f}..{max(success):.2f}", f"{sum(initialization) / len(initialization):.0f}",
                  max(initialization), ",".join(pythons), f"{time.monotonic() - started:.0f}")
        for line in failed:
            table.note(f"n = {n} failed: {line}")
    bar.close()
    record.finish()


if __name__ == "__main__":
    main()

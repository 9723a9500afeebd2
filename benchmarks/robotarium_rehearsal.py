"""Robotarium packages of the shipped policy, rehearsed (issue: the Robotarium bridge).

Prints, with the machine it ran on, for n = 4, 8, 16, 20 robots with the `paper` impairment profile and
10 random goal sets (seeds 0..9): how many packages the stand-in accepts, the total too-close pairs,
boundary errors and actuator overruns, and the success rate (robots within 0.075 m of their goals at
the end) as mean and range. Target: zero errors everywhere, success >= 0.95.

Usage: python benchmarks/robotarium_rehearsal.py [--seeds 10] [--robots 4 8 16 20] [--checkpoint DIR]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.machine import describe_machine  # noqa: E402
from robotarium_bridge.export import export_package  # noqa: E402
from robotarium_bridge.rehearse import rehearse_package  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--checkpoint", type=Path, default=Path("checkpoints/robotarium_navigation"))
    parser.add_argument("--profile", default="paper")
    parser.add_argument("--robots", type=int, nargs="*", default=[4, 8, 16, 20])
    args = parser.parse_args()
    print(f"machine: {describe_machine()}")
    print(f"{args.checkpoint}, profile {args.profile}, {args.seeds} goal sets per team size")
    print(f"{'robots':>6} {'accepted':>9} {'too close':>10} {'outside':>8} {'actuator':>9} {'success mean':>13} {'min..max':>12}")
    for n in args.robots:
        reports = []
        with tempfile.TemporaryDirectory() as work:
            for seed in range(args.seeds):
                package = export_package(args.checkpoint, n, Path(work) / f"n{n}_s{seed}", profile=args.profile, seed=seed)
                reports.append(rehearse_package(package.with_suffix("")))
        success = [r.get("success_rate", 0.0) for r in reports]
        print(f"{n:>6} {sum(bool(r.get('accepted')) for r in reports):>6}/{len(reports):<2} "
              f"{sum(r.get('robots_too_close', 0) for r in reports):>10} {sum(r.get('robots_outside_boundaries', 0) for r in reports):>8} "
              f"{sum(r.get('exceeded_actuator_limits', 0) for r in reports):>9} {sum(success) / len(success):>13.2f} "
              f"{min(success):>5.2f}..{max(success):.2f}", flush=True)


if __name__ == "__main__":
    main()

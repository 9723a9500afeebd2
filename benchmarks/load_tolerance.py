"""Whether a starved machine changes a lockstep run: the same run idle and beside busy loops.

Runs the main job's co-simulation (the experiment given, default experiments/cosim_default.toml: 8 robots, paper
profile, PyBullet, the default deadlines) twice with the same seed: once on the machine as it is, once while
``--loops`` processes spin on the CPU (started by pid, stopped by pid). Prints, with the machine: the load average
during each run, its ticks per second, its deadline misses, and whether every metric (per robot and the link
fates included) equals the idle twin's (issue: a run that no one can stall, item 6).

Usage: python benchmarks/load_tolerance.py [--loops 3] [--ticks 600] [--robots 8] [--out RUN_DIR] [experiment.toml]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents.launcher import run_cosim  # noqa: E402
from configuration.benchmark_record import BenchmarkRecord, add_out_argument  # noqa: E402
from tests.busy_loops import BusyLoops  # noqa: E402

IGNORED = ("run_dir", "agents", "network")
"""Metrics keys that name the run or its processes, or time the bus on the wall clock (``network``: measured round
trips), rather than what happened."""


def comparable(metrics: dict) -> dict:
    """The metrics that must not change with the machine's load: all but IGNORED, and the recording without its path."""
    kept = {k: v for k, v in metrics.items() if k not in IGNORED}
    recording = dict(kept.get("recording", {}))
    recording["recorder"] = {k: v for k, v in recording.get("recorder", {}).items() if k != "file"}
    return {**kept, "recording": recording}


def timed_run(experiment: Path | None, settings: dict, root: Path) -> tuple[dict, float, float]:
    started = time.monotonic()
    metrics = run_cosim(experiment, settings, out=open(os.devnull, "w"), runs_root=root)
    return metrics, time.monotonic() - started, os.getloadavg()[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("experiment", nargs="?", type=Path, default=None)
    parser.add_argument("--loops", type=int, default=3)
    parser.add_argument("--ticks", type=int, default=600)
    parser.add_argument("--robots", type=int, default=None)
    add_out_argument(parser)
    args = parser.parse_args()
    record = BenchmarkRecord.from_arguments(__file__, __doc__, args.out)
    settings = {"ticks": args.ticks, **({"robots": args.robots} if args.robots else {})}
    with tempfile.TemporaryDirectory() as root:
        idle, idle_s, idle_load = timed_run(args.experiment, {**settings, "run": "idle"}, Path(root))
        with BusyLoops(args.loops):
            busy, busy_s, busy_load = timed_run(args.experiment, {**settings, "run": "busy"}, Path(root))
    idle_kept, busy_kept = comparable(idle), comparable(busy)
    differing = sorted(k for k in idle_kept if idle_kept[k] != busy_kept.get(k))
    table = record.table(f"The same co-simulation ({args.experiment or 'experiments/cosim_default.toml'}, "
                         f"{args.ticks} ticks) idle and beside {args.loops} busy loops",
                         ["run", "load (1 min)", "ticks/s", "deadline misses", "success"])
    for name, metrics, wall_s, load in (("idle", idle, idle_s, idle_load), (f"{args.loops} loops", busy, busy_s, busy_load)):
        table.row(name, f"{load:.1f}", f"{metrics['ticks'] / wall_s:.1f}", metrics["deadline_misses"],
                  f"{metrics['success_rate']:.3f}")
    table.note("Metrics equal to the idle twin's: " + ("yes." if not differing else f"no, they differ in {differing}."))
    record.finish()

if __name__ == "__main__":
    main()

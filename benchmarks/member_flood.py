"""What one member's flood costs the run: router and recorder memory, the recording's size, the metrics.

Runs a 4-robot kinematic lockstep run twice with the same seed: once as it is (the twin), once while robot 1,
with its own credentials (read from its agent's environment, as an attacker on its computer would), puts random
60 KB samples on its own round-1 key as fast as it can for ``--flood-s`` seconds. Every receiver refuses them
(oversized). Prints, with the machine: the samples and bytes sent, the peak resident memory of the launcher's
process (the run's router) and of the recorder during each run, run.mcap's size against the twin's, and whether
the metrics equal the twin's (issue: a run that no one can stall, must-show 3: each under 300 MB, under 2x).

Usage: python benchmarks/member_flood.py [--flood-s 30] [--ticks 3000] [--out RUN_DIR]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents.launcher import run_cosim  # noqa: E402
from configuration.benchmark_record import BenchmarkRecord, add_out_argument  # noqa: E402
from bus.keys import RunKeys  # noqa: E402
from bus.session import declare_publisher  # noqa: E402
from tests.intruder import Intruder  # noqa: E402

CHECKPOINT = Path(__file__).resolve().parents[1] / "checkpoints" / "robotarium_navigation"
COMPARED = ("success_rate", "collisions", "boundary_errors", "deadline_misses", "travel_distance_mean_m",
            "final_distance_mean_m", "per_robot")
PATIENT = "round_deadline_s = 30.0\n[world]\ncommand_deadline_s = 30.0\n"
"""Deadlines long enough that the flood's load can only slow the lockstep run, never change what it computes."""


def resident_mb(pid: int | str) -> float:
    """VmRSS of a process in MB (0 once it is gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


class PeakMemory:
    """Samples the launcher's (this process's) and the recorder's resident memory every 0.1 s while it is entered."""

    def __init__(self, run: str):
        self.run, self.stop = run, threading.Event()
        self.launcher_mb = self.recorder_mb = 0.0
        self.thread = threading.Thread(target=self._sample, daemon=True)

    def _sample(self) -> None:
        while not self.stop.is_set():
            self.launcher_mb = max(self.launcher_mb, resident_mb("self"))
            pids = subprocess.run(["pgrep", "-f", f"bus.recorder --run {self.run} "], capture_output=True, text=True).stdout.split()
            for pid in pids:
                self.recorder_mb = max(self.recorder_mb, resident_mb(pid))
            time.sleep(0.1)

    def __enter__(self) -> "PeakMemory":
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop.set()
        self.thread.join()


def run_once(folder: Path, run: str, ticks: int) -> tuple[dict, PeakMemory]:
    experiment = folder / f"{run}.toml"
    folder.mkdir(parents=True, exist_ok=True)
    experiment.write_text(PATIENT)
    settings = {"robots": 4, "backend": "kinematic", "ticks": ticks, "profile": "perfect", "run": run, "seed": 3,
                "checkpoint": str(CHECKPOINT)}
    with PeakMemory(run) as memory:
        metrics = run_cosim(experiment, settings, out=open(os.devnull, "w"), runs_root=folder)
    return metrics, memory


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--flood-s", type=float, default=30.0)
    parser.add_argument("--ticks", type=int, default=3000)
    parser.add_argument("--sample-bytes", type=int, default=60_000)
    add_out_argument(parser)
    args = parser.parse_args()
    record = BenchmarkRecord.from_arguments(__file__, __doc__, args.out)
    with tempfile.TemporaryDirectory() as scratch:
        twin, twin_memory = run_once(Path(scratch) / "twin", "flood", args.ticks)
        sent = {"samples": 0}

        def flood(session, stop):
            publisher = declare_publisher(session, RunKeys("flood").robot_round(1, 1))
            started = time.monotonic()
            while not stop.is_set() and time.monotonic() - started < args.flood_s:
                publisher.put(os.urandom(args.sample_bytes))
                sent["samples"] += 1
            sent["seconds"] = time.monotonic() - started
            return sent["samples"]

        with Intruder("flood", flood):
            flooded, memory = run_once(Path(scratch) / "flooded", "flood", args.ticks)
        twin_size = Path(twin["run_dir"], "run.mcap").stat().st_size
        size = Path(flooded["run_dir"], "run.mcap").stat().st_size
    same = all(flooded[key] == twin[key] for key in COMPARED)
    table = record.table(f"A 4-robot kinematic run of {args.ticks} ticks, and its twin flooded by robot 1 on its own "
                         f"round-1 key: {sent['samples']} samples of {args.sample_bytes} B in "
                         f"{sent.get('seconds', 0):.1f} s ({sent['samples'] * args.sample_bytes / 1e9:.2f} GB)",
                         ["figure", "twin", "flooded", "flooded / twin"])
    table.row("peak resident memory of the launcher (router), MB", f"{twin_memory.launcher_mb:.0f}",
              f"{memory.launcher_mb:.0f}", f"{memory.launcher_mb / twin_memory.launcher_mb:.2f}x")
    table.row("peak resident memory of the recorder, MB", f"{twin_memory.recorder_mb:.0f}", f"{memory.recorder_mb:.0f}",
              f"{memory.recorder_mb / twin_memory.recorder_mb:.2f}x")
    table.row("run.mcap, MB", f"{twin_size / 1e6:.1f}", f"{size / 1e6:.1f}", f"{size / twin_size:.2f}x")
    table.note(f"Metrics equal to the twin's: {same}; problems: {flooded['problems']}; recorder refused: "
               f"{flooded['recording']['recorder'].get('not_decoded')}. Target: each under 300 MB, under 2x.")
    record.finish()

if __name__ == "__main__":
    main()

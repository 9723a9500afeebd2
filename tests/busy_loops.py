"""Processes that spin on the CPU, started and stopped by pid: a busy machine for load-tolerance tests and benchmarks."""

from __future__ import annotations

import subprocess
import sys


class BusyLoops:
    """``with BusyLoops(3):`` runs three Python processes that spin until the block ends (each killed by its pid)."""

    def __init__(self, count: int):
        self.count = count
        self.processes: list[subprocess.Popen] = []

    def __enter__(self) -> BusyLoops:
        self.processes = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(self.count)]
        return self

    def __exit__(self, *_) -> None:
        for process in self.processes:
            process.kill()
        for process in self.processes:
            process.wait()

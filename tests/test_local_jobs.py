"""Jobs run here in a pool of processes (agents/scheduler.run_jobs) stop when the process that runs the study dies."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WAIT_S = 120.0


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie has finished: it only waits to be reaped by its (new) parent
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def _wait_for(condition, what) -> None:
    deadline = time.monotonic() + WAIT_S
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what if isinstance(what, str) else what()}"
        time.sleep(0.05)


def test_pool_workers_get_sigterm_and_take_no_queued_job_when_the_study_process_is_killed(tmp_path):
    study = tmp_path / "study.py"
    study.write_text(textwrap.dedent(f"""
        import os, signal, sys, threading
        from pathlib import Path
        sys.path.insert(0, {str(ROOT)!r})
        from agents.scheduler import run_jobs

        def job(folder):
            got = threading.Event()
            signal.signal(signal.SIGTERM, lambda *_: got.set())
            Path(folder, f"{{os.getpid()}}.started").touch()
            got.wait()
            Path(folder, f"{{os.getpid()}}.sigterm").touch()

        if __name__ == "__main__":
            run_jobs(job, [({str(tmp_path)!r},)] * 4, lambda _: None, workers=2)  # two jobs queued behind
    """))
    parent = subprocess.Popen([sys.executable, str(study)], cwd=tmp_path)
    try:
        _wait_for(lambda: len(list(tmp_path.glob("*.started"))) == 2, "both jobs to start")
        workers = [int(p.stem) for p in tmp_path.glob("*.started")]
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        _wait_for(lambda: len(list(tmp_path.glob("*.sigterm"))) == 2, "both workers to get SIGTERM")
        _wait_for(lambda: not any(_alive(pid) for pid in workers), lambda: f"both workers to exit: {[_state(pid) for pid in workers]}")
        assert len(list(tmp_path.glob("*.started"))) == 2, "a worker took a queued job after the study died"
    finally:
        if parent.poll() is None:
            parent.kill()
        for p in tmp_path.glob("*.started"):
            if _alive(int(p.stem)):
                os.kill(int(p.stem), signal.SIGKILL)


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text() + Path(f"/proc/{pid}/wchan").read_text()
    except OSError:
        return "gone"

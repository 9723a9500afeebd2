"""``phmarl rehearse DIR``: run a package's unmodified main script as the Robotarium's servers would, locally.

The script runs headless in a copy of the package, in the server-like environment
(robotarium_bridge/server_env.py: Python 3.10 with the servers' numpy, scipy, cvxopt and matplotlib, and
nothing of the project on its path) with robotarium_bridge/standin as ``rps``: the real V2 simulator's
behaviour, the initialization phase included (forced on, as the verifier does), seeded so that a
rehearsal repeats. The verdict the Robotarium would give comes from the stand-in's ``debug()``, with the
Python and library versions that ran it; the metrics from the script's own ``metrics.json``.
``backend="pybullet"`` moves the robots in the testbed's PyBullet world, which needs the project's own
Python (the servers have no PyBullet). Exit status of the command: 0 accepted, 1 rejected (collisions or
boundary errors, initial conditions not reached, or over 900 s).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from contextlib import nullcontext
from pathlib import Path

from configuration.progress import Progress
from configuration.threads import ONE_BLAS_THREAD
from robotarium_bridge.server_env import server_environment

STANDIN = Path(__file__).resolve().parent / "standin"
ENVIRONMENTS = ("server", "project")


def _iterations(package: Path) -> int:
    """The package's own iteration count (policy_config.json), 0 when it does not say."""
    try:
        return int(json.loads((package / "policy_config.json").read_text())["iterations"])
    except (OSError, ValueError, KeyError, TypeError):
        return 0


def _run_with_progress(command: list[str], cwd: Path, env: dict, timeout_s: float, progress_path: Path, iterations: int,
                       log, show_progress: bool) -> subprocess.CompletedProcess:
    """Run the script, showing the stand-in's phase and iterations (robotarium_bridge/standin) as they go."""
    import time

    with tempfile.TemporaryFile("w+") as stdout, tempfile.TemporaryFile("w+") as stderr:
        process = subprocess.Popen(command, cwd=cwd, env=env, stdout=stdout, stderr=stderr, text=True)
        deadline = time.monotonic() + timeout_s
        with Progress(iterations, f"rehearse {cwd.name}", "iteration", stream=log) if show_progress else nullcontext() as bar:
            while process.poll() is None:
                if time.monotonic() > deadline:
                    process.kill()
                    process.wait()
                    raise subprocess.TimeoutExpired(command, timeout_s)
                time.sleep(0.25)
                if bar is not None and progress_path.exists():
                    phase, _, count = progress_path.read_text().partition(" ")
                    if count.strip().isdigit():
                        done = int(count) if phase == "experiment" else 0
                        bar.update_to(done, f"initializing: {count.strip()} iterations" if phase == "initializing" else "")
        stdout.seek(0)
        stderr.seek(0)
        return subprocess.CompletedProcess(command, process.returncode, stdout.read(), stderr.read())


def rehearse_package(package: Path, timeout_s: float = 1800, backend: str = "standin", environment: str = "server",
                     seed: int = 0, log=sys.stderr, show_progress: bool = False) -> dict:
    """The verdict and metrics of the package's main script.

    ``environment``: "server" (the server-like venv) or "project" (this Python, with the project's libraries);
    ``seed`` seeds the stand-in's random draws (charger slots, waypoints); ``show_progress``: a progress bar on
    ``log`` while the script runs."""
    if backend not in ("standin", "pybullet"):
        raise ValueError(f"--backend: {backend!r} is not standin or pybullet")
    if environment not in ENVIRONMENTS:
        raise ValueError(f"--environment: {environment!r} is not one of {', '.join(ENVIRONMENTS)}")
    package = Path(package)
    if not (package / "main.py").is_file():
        raise ValueError(f"{package}: not a package (no main.py)")
    if backend == "pybullet" and environment == "server":
        print("rehearse: the PyBullet backend runs in the project's Python (the servers have no PyBullet)", file=log)
        environment = "project"
    if environment == "server":
        server = server_environment(log=log)
        python, ran_in = str(server.python), {"environment": "server" if server.server_like else "server-fallback",
                                              "note": server.note}
        if not server.server_like:
            print(f"rehearse: {server.note}", file=log)
    else:
        python, ran_in = sys.executable, {"environment": "project", "note": f"the project's Python ({sys.executable})"}
    with tempfile.TemporaryDirectory(prefix="phmarl-rehearse-") as work:
        copy = Path(work) / "package"
        shutil.copytree(package, copy)
        verdict_path = Path(work) / "verdict.json"
        variables = {"PYTHONPATH": str(STANDIN), "MPLBACKEND": "Agg", "PYTHONNOUSERSITE": "1",
                     "PHMARL_STANDIN_VERDICT": str(verdict_path), "PHMARL_STANDIN_FORCE_INITIALIZATION": "1",
                     "PHMARL_STANDIN_SEED": str(seed), "PHMARL_STANDIN_BACKEND": backend,
                     "PHMARL_TESTBED_ROOT": str(STANDIN.parents[1])}
        keep = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "PHMARL_", "VIRTUAL_ENV"))}
        progress_path = Path(work) / "progress.txt"
        variables["PHMARL_STANDIN_PROGRESS"] = str(progress_path)
        completed = _run_with_progress([python, "main.py"], copy, {**ONE_BLAS_THREAD, **keep, **variables}, timeout_s, progress_path,
                                       _iterations(copy), log, show_progress)
        if completed.returncode != 0 or not verdict_path.exists():
            return {"accepted": False, **ran_in, "error": completed.stderr[-2000:], "stdout": completed.stdout[-2000:]}
        verdict = json.loads(verdict_path.read_text())
        metrics = json.loads((copy / "metrics.json").read_text())
    return {**verdict, **ran_in, "success_rate": metrics["success_rate"], "metrics": metrics,
            "log": completed.stdout[-2000:]}

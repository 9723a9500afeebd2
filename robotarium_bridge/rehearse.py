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
from pathlib import Path

from robotarium_bridge.server_env import server_environment

STANDIN = Path(__file__).resolve().parent / "standin"
ENVIRONMENTS = ("server", "project")


def rehearse_package(package: Path, timeout_s: float = 1800, backend: str = "standin", environment: str = "server",
                     seed: int = 0, log=sys.stderr) -> dict:
    """The verdict and metrics of the package's main script.

    ``environment``: "server" (the server-like venv) or "project" (this Python, with the project's libraries);
    ``seed`` seeds the stand-in's random draws (charger slots, waypoints)."""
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
        completed = subprocess.run([python, "main.py"], cwd=copy, env={**keep, **variables}, capture_output=True,
                                   text=True, timeout=timeout_s)
        if completed.returncode != 0 or not verdict_path.exists():
            return {"accepted": False, **ran_in, "error": completed.stderr[-2000:], "stdout": completed.stdout[-2000:]}
        verdict = json.loads(verdict_path.read_text())
        metrics = json.loads((copy / "metrics.json").read_text())
    return {**verdict, **ran_in, "success_rate": metrics["success_rate"], "metrics": metrics,
            "log": completed.stdout[-2000:]}

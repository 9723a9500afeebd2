"""``phmarl rehearse DIR``: run a package's unmodified main script against the local Robotarium stand-in.

The script runs headless in a copy of the package, with robotarium_bridge/standin on its path as
``rps`` (robots move by exact unicycle kinematics, or in the testbed's PyBullet world); the verdict the Robotarium would give comes from the stand-in's ``debug()``, the metrics
from the script's own ``metrics.json``. Exit status: 0 accepted, 1 rejected (collisions or boundary
errors, or over 900 s).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

STANDIN = Path(__file__).resolve().parent / "standin"


def rehearse_package(package: Path, drive_to_start: bool = True, timeout_s: float = 1800, backend: str = "standin") -> dict:
    """The verdict and metrics of the package's main script; ``backend`` "pybullet" moves the robots in PyBullet."""
    if backend not in ("standin", "pybullet"):
        raise ValueError(f"--backend: {backend!r} is not standin or pybullet")
    package = Path(package)
    if not (package / "main.py").is_file():
        raise ValueError(f"{package}: not a package (no main.py)")
    with tempfile.TemporaryDirectory(prefix="phmarl-rehearse-") as work:
        copy = Path(work) / "package"
        shutil.copytree(package, copy)
        verdict_path = Path(work) / "verdict.json"
        environment = {**os.environ, "PYTHONPATH": str(STANDIN), "MPLBACKEND": "Agg",
                       "PHMARL_STANDIN_VERDICT": str(verdict_path),
                       "PHMARL_STANDIN_DRIVE_TO_START": "1" if drive_to_start else "0",
                       "PHMARL_STANDIN_BACKEND": backend, "PHMARL_TESTBED_ROOT": str(STANDIN.parents[1])}
        completed = subprocess.run([sys.executable, "main.py"], cwd=copy, env=environment, capture_output=True, text=True,
                                   timeout=timeout_s)
        if completed.returncode != 0 or not verdict_path.exists():
            return {"accepted": False, "error": completed.stderr[-2000:], "stdout": completed.stdout[-2000:]}
        verdict = json.loads(verdict_path.read_text())
        metrics = json.loads((copy / "metrics.json").read_text())
    return {**verdict, "success_rate": metrics["success_rate"], "metrics": metrics, "log": completed.stdout[-2000:]}

"""A Python like the Robotarium servers': 3.10 with their numpy, scipy, cvxopt and matplotlib, and nothing else.

The venv is built once per interpreter and library list, in the cache folder
(``$PHMARL_CACHE_DIR``, else ``$XDG_CACHE_HOME/phmarl-testbed``, else ``~/.cache/phmarl-testbed``), and
reused. The interpreter: ``$PHMARL_ROBOTARIUM_PYTHON`` when set, else pyenv's 3.10 (``pyenv prefix 3.10``),
else ``python3.10`` on the PATH. Without any, the venv is built from the current Python with the same
libraries, and says so: a rehearsal there cannot catch syntax or standard library the servers lack.

    python -m robotarium_bridge.server_env     # build it now (make setup does), print what it holds
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

SERVER_PYTHON = "3.10"
SERVER_LIBRARIES = {"numpy": "2.2.6", "scipy": "1.15.3", "cvxopt": "1.3.2", "matplotlib": "3.10.8"}
"""REFERENCE.md 4b: the versions on the Robotarium's servers (each the last release for Python 3.10)."""
READY = "phmarl-server-env.json"


@dataclass(frozen=True)
class ServerEnvironment:
    python: Path
    """The venv's interpreter."""
    python_version: str
    server_like: bool
    """True when the interpreter is the servers' Python version."""
    note: str
    """One line for the user: what this environment is, and what it cannot catch."""


def cache_root() -> Path:
    if os.environ.get("PHMARL_CACHE_DIR"):
        return Path(os.environ["PHMARL_CACHE_DIR"])
    base = Path(os.environ["XDG_CACHE_HOME"]) if os.environ.get("XDG_CACHE_HOME") else Path.home() / ".cache"
    return base / "phmarl-testbed"


def find_python(version: str, variable: str = "") -> Path | None:
    """An interpreter of Python ``version`` ("3.10"): the one ``$variable`` names, else pyenv's (``pyenv prefix``), else
    ``python<version>`` on the PATH; None when none is."""
    candidates = []
    if variable and os.environ.get(variable):
        candidates.append(Path(os.environ[variable]))
    pyenv = shutil.which("pyenv")
    if pyenv:
        found = subprocess.run([pyenv, "prefix", version], capture_output=True, text=True, timeout=30)
        if found.returncode == 0 and found.stdout.strip():
            candidates.append(Path(found.stdout.strip().splitlines()[0]) / "bin" / f"python{version}")
    on_path = shutil.which(f"python{version}")
    if on_path:
        candidates.append(Path(on_path))
    for candidate in candidates:
        if candidate.is_file() and _version(candidate).startswith(f"{version}."):
            return candidate
    return None


def find_server_python() -> Path | None:
    """An interpreter of the servers' Python version, or None (see the module docstring for where it looks)."""
    return find_python(SERVER_PYTHON, "PHMARL_ROBOTARIUM_PYTHON")


@functools.lru_cache(maxsize=None)
def _version(python: Path) -> str:
    """The interpreter's version (asked once per interpreter and process)."""
    try:
        done = subprocess.run([str(python), "-c", "import platform; print(platform.python_version())"],
                              capture_output=True, text=True, timeout=60)
    except OSError:
        return ""
    return done.stdout.strip() if done.returncode == 0 else ""


def cached_venv(base: Path, requirements: list[str], folder: Path, record: dict, what: str, announce: str = "",
                log=sys.stderr) -> Path:
    """The venv ``folder`` of interpreter ``base`` with ``requirements`` installed from the registries, built when it is
    not there yet (into a temporary folder renamed when complete, so a half-built one is never used; ``record`` is
    written into it; ``announce`` goes to ``log`` first); returns its interpreter. A failed build is a RuntimeError
    naming ``what``."""
    if not (folder / READY).is_file():
        if announce:
            print(announce, file=log, flush=True)
        building = folder.with_name(f"{folder.name}.building-{os.getpid()}")
        shutil.rmtree(building, ignore_errors=True)
        building.parent.mkdir(parents=True, exist_ok=True)
        steps = [[str(base), "-m", "venv", str(building)],
                 [str(building / "bin" / "python"), "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
                  *requirements]]
        for command in steps:
            done = subprocess.run(command, capture_output=True, text=True)
            if done.returncode != 0:
                shutil.rmtree(building, ignore_errors=True)
                raise RuntimeError(f"could not build {what}: {' '.join(command)}: "
                                   f"{done.stderr.strip().splitlines()[-1] if done.stderr.strip() else done.returncode}")
        (building / READY).write_text(json.dumps(record) + "\n")
        try:
            building.rename(folder)
        except OSError:  # built meanwhile by another process: use that one
            shutil.rmtree(building, ignore_errors=True)
    return folder / "bin" / "python"


def server_environment(log=sys.stderr) -> ServerEnvironment:
    """The cached server-like venv, built first when missing (about 20 s from the registries)."""
    base = find_server_python()
    server_like = base is not None
    if base is None:
        base = Path(sys.executable)
    version = _version(base)
    pins = [f"{name}=={release}" for name, release in SERVER_LIBRARIES.items()]
    digest = hashlib.sha256(json.dumps([version, pins]).encode()).hexdigest()[:12]
    folder = cache_root() / f"robotarium-server-py{version}-{digest}"
    if server_like:
        note = f"server-like venv: Python {version} with {', '.join(pins)} ({folder})"
    else:
        note = (f"no Python {SERVER_PYTHON} found (PHMARL_ROBOTARIUM_PYTHON, pyenv prefix {SERVER_PYTHON}, "
                f"python{SERVER_PYTHON}): rehearsing with Python {version} and the servers' libraries; syntax or "
                f"standard library newer than {SERVER_PYTHON} goes unnoticed")
    python = cached_venv(base, pins, folder, {"python": version, "libraries": SERVER_LIBRARIES},
                         "the Robotarium server environment", announce=f"building the Robotarium server environment ({note})",
                         log=log)
    return ServerEnvironment(python=python, python_version=version, server_like=server_like, note=note)


def main() -> int:
    try:
        environment = server_environment()
    except RuntimeError as error:
        print(f"phmarl: {error}", file=sys.stderr)
        return 1
    print(environment.note)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

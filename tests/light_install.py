"""Core-install venvs of other Pythons (3.10, 3.12, 3.13: what robot computers run), for tests/test_light_install.py.

Each venv holds the core dependencies of pyproject.toml, as ``pip install phmarl-testbed`` would bring them on that
Python, installed from the registries once per interpreter and dependency list into the cache folder
(robotarium_bridge.server_env.cache_root) and reused. The project's own code runs from the checkout
(``PYTHONPATH``), so that a test runs today's code; that the wheel installs there is checked apart (pip resolves
it against the venv with no index).
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from pathlib import Path

from robotarium_bridge.server_env import _version, cache_root, cached_venv, find_python

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

REPO = Path(__file__).resolve().parents[1]


def core_requirements() -> list[str]:
    """[project].dependencies of pyproject.toml: the core install."""
    return list(tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["dependencies"])


def core_venv(version: str) -> Path | None:
    """The interpreter of a cached core-install venv of Python ``version``; None when this machine has no such Python."""
    base = find_python(version)
    if base is None:
        return None
    full_version = _version(base)
    requirements = core_requirements()
    digest = hashlib.sha256(json.dumps([full_version, requirements]).encode()).hexdigest()[:12]
    return cached_venv(base, requirements, cache_root() / f"core-install-py{full_version}-{digest}",
                       {"python": full_version, "requirements": requirements},
                       f"a core-install venv of Python {full_version}")


def checkout_environment(**extra: str) -> dict[str, str]:
    """The environment that runs the checkout's code with another venv's interpreter."""
    environment = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONHOME")}
    return {**environment, "PYTHONPATH": str(REPO), **extra}

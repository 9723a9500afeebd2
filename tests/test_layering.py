"""The layout's rules, read from the sources: who never imports whom, and the per-robot step written once."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("agents", "bus", "configuration", "controllers", "robotarium_bridge", "training", "world")
NEVER_IMPORTS = {
    "controllers": {"bus", "agents", "robotarium_bridge", "training"},
    "training": {"bus", "agents", "robotarium_bridge"},
    "world": {"agents", "robotarium_bridge", "controllers", "training"},
    "bus": {"controllers", "world", "agents", "robotarium_bridge", "training"},
    "robotarium_bridge": {"agents", "training"},
    "configuration": set(PACKAGES) - {"configuration"},
}
"""README's layout table (and DESIGN.md's, with world no longer importing controllers, and the SAC stack in training/:
what a deployed robot runs, controllers/, never imports it)."""


def project_imports(path: Path) -> set[str]:
    """The project packages a source file imports (top-level names)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            found.add(node.module.split(".")[0])
    return found & set(PACKAGES)


def sources(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


@pytest.mark.parametrize("package", sorted(NEVER_IMPORTS))
def test_a_package_never_imports_what_the_layout_forbids(package):
    offending = {str(path.relative_to(ROOT)): sorted(project_imports(path) & NEVER_IMPORTS[package])
                 for path in sources(package)}
    offending = {path: names for path, names in offending.items() if names}
    assert not offending, f"{package} must never import {sorted(NEVER_IMPORTS[package])}: {offending}"


STEP_CALLS = {
    "integrate with the trained model": re.compile(r"\.integrate\("),
    "map to the unicycle": re.compile(r"\bplanar_to_unicycle\("),
    "filter through the robot's share of the certificate": re.compile(r"\bfilter_robot_command\("),
    "the three rounds": re.compile(r"\.round(2|3)_messages?\("),
}
WHERE_IT_IS_DEFINED = {"controllers/unicycle_mapping.py", "controllers/barrier_certificates.py",
                       "controllers/three_rounds.py"}
"""The functions' own modules."""


@pytest.mark.parametrize("step", sorted(STEP_CALLS))
def test_the_per_robot_step_is_called_only_from_the_robot_runtime(step):
    pattern = STEP_CALLS[step]
    callers = {str(path.relative_to(ROOT)) for package in PACKAGES for path in sources(package)
               if pattern.search(path.read_text())} - WHERE_IT_IS_DEFINED
    assert callers == {"controllers/robot_runtime.py"}, f"{step}: called from {sorted(callers)}"

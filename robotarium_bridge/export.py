"""``phmarl export``: a policy checkpoint as a Robotarium submission, a flat folder of files and a zip of it.

The Robotarium's upload form takes files, not folders, and its servers run Python 3.10 with numpy,
scipy, cvxopt and matplotlib (REFERENCE.md 4b). The package: ``main.py`` (written from
robotarium_bridge/main_template.py against the current API: keyword-only constructor with a plain
int, ``show_figure=True``, explicit initial conditions 0.45 m apart and 0.2 m inside the walls, a
fixed number of iterations, ``get_poses()`` once per ``step()``, ``debug()`` with the older
``call_at_scripts_end()`` as fallback), ``policy_config.json`` (team size, goals, initial conditions,
impairment profile, seed), ``weights.npz``, the testbed's modules the script needs (``package_sources``:
what main.py imports of the project and what those import, read from the sources, each module a file
``package_module.py`` with its imports rewritten: the robot runtime controllers/robot_runtime.py and
the receiving end of the impairment layer) and a README. It never ships ``rps``.
"""

from __future__ import annotations

import ast
import json
import shutil
import zipfile
from pathlib import Path

import numpy as np

from bus.impairment.profile_files import load_profile
from controllers.numpy_runtime import RUNTIME_KINDS
from controllers.robot_runtime import (CERTIFICATES, CONTROL_PERIOD_S, GOAL_REACHED_M, deployment_r_comm_m, load_checkpoint_policy,
                                      policy_period_ticks)
from configuration import ConfigError
from world.contract import separated_points

ROOT = Path(__file__).resolve().parents[1]
MAIN_TEMPLATE = ROOT / "robotarium_bridge" / "main_template.py"
PROJECT_PACKAGES = ("agents", "bus", "configuration", "controllers", "robotarium_bridge", "world")
ITERATIONS = 1800
"""59.4 s of experiment: with the drive to start it stays far inside the 900 s limit."""


START_SEPARATION_M = 0.45
START_HALF_EXTENT_M = (1.4, 0.8)
"""Initial conditions 0.45 m apart and at least 0.2 m inside the walls (REFERENCE.md section 4)."""


def initial_positions(rng: np.random.Generator, robots: int) -> np.ndarray:
    """(n, 2) random positions START_SEPARATION_M apart; a jittered grid when random placement jams (large teams)."""
    try:
        return separated_points(rng, robots, START_HALF_EXTENT_M, START_SEPARATION_M, tries=2000)
    except ConfigError:
        hx, hy = START_HALF_EXTENT_M
        columns = int(np.ceil(np.sqrt(robots * hx / hy)))
        rows = int(np.ceil(robots / columns))
        grid = np.array([(x, y) for y in np.linspace(-hy, hy, rows) for x in np.linspace(-hx, hx, columns)])[:robots]
        spacing = min(2 * hx / max(columns - 1, 1), 2 * hy / max(rows - 1, 1))
        jitter = (spacing - START_SEPARATION_M) / 2 * 0.9
        return np.clip(grid + rng.uniform(-jitter, jitter, grid.shape), [-hx, -hy], [hx, hy])


def _module_file(module: str) -> Path | None:
    """The source file of a project module (a package's ``__init__.py``), None when it is not one of ours."""
    if module.split(".")[0] not in PROJECT_PACKAGES:
        return None
    path = ROOT.joinpath(*module.split("."))
    source = path / "__init__.py" if path.is_dir() else path.with_suffix(".py")
    return source if source.is_file() else None


def flat_module_name(module: str) -> str:
    """The module's name in a flat package: ``controllers.robot_runtime`` -> ``controllers_robot_runtime``."""
    return module.replace(".", "_")


def _flat_import(node: ast.Import | ast.ImportFrom, where: str) -> tuple[str, list[str]] | None:
    """The statement that imports the same names from the flat modules, and those modules; None when ``node``
    imports nothing of the project."""
    if isinstance(node, ast.Import):
        project = [alias for alias in node.names if _module_file(alias.name)]
        if not project:
            return None
        if len(project) != len(node.names) or any("." in a.name and a.asname is None for a in project):
            raise ValueError(f"{where}: write project imports as `from package.module import name` or "
                             f"`import package.module as name`, one statement of project modules only")
        modules = [alias.name for alias in project]
        return "; ".join(f"import {flat_module_name(a.name)} as {a.asname or a.name}" for a in project), modules
    if node.level:
        raise ValueError(f"{where}: relative imports cannot be flattened; import from the project's packages")
    if not node.module or _module_file(node.module) is None:
        return None
    statements, names, modules = [], [], []
    for alias in node.names:
        submodule = f"{node.module}.{alias.name}"
        if _module_file(submodule):
            statements.append(f"import {flat_module_name(submodule)} as {alias.asname or alias.name}")
            modules.append(submodule)
        else:
            names.append(alias.name if alias.asname is None else f"{alias.name} as {alias.asname}")
    if names:
        statements.insert(0, f"from {flat_module_name(node.module)} import {', '.join(names)}")
        modules.append(node.module)
    return "; ".join(statements), modules


def flattened_source(source: str, where: str) -> tuple[str, list[str]]:
    """``source`` with every import of a project module rewritten to its flat module (``flat_module_name``),
    and the project modules it imports. Imports inside functions and ``try`` blocks are rewritten too."""
    tree = ast.parse(source)
    lines = source.splitlines(keepends=True)
    offsets = [0]
    for line in lines:
        offsets.append(offsets[-1] + len(line))
    edits, modules = [], []
    for node in ast.walk(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            flat = _flat_import(node, f"{where}:{node.lineno}")
            if flat is not None:
                start = offsets[node.lineno - 1] + node.col_offset
                end = offsets[node.end_lineno - 1] + node.end_col_offset
                edits.append((start, end, flat[0]))
                modules += flat[1]
    for start, end, text in sorted(edits, reverse=True):
        source = source[:start] + text + source[end:]
    return source, modules


def package_sources(entry: Path = MAIN_TEMPLATE) -> dict[str, str]:
    """The flat package's Python files: ``main.py`` (``entry``) and every project module it imports, directly or
    through another, each as ``<flat_module_name>.py`` with its imports rewritten. No folders, no ``__init__.py``
    of a package whose module nothing names."""
    main, pending = flattened_source(Path(entry).read_text(), "main.py")
    files = {"main.py": main}
    while pending:
        module = pending.pop()
        name = f"{flat_module_name(module)}.py"
        if name in files:
            continue
        source = _module_file(module)
        text, imported = flattened_source(source.read_text(), str(source.relative_to(ROOT)))
        files[name] = text
        pending += imported
    return dict(sorted(files.items()))


MADE_BY = "phmarl export"


def _clear_previous_package(out: Path, force: bool) -> None:
    """Make room for a package in ``out``: it must be missing or empty; with ``force``, a previous package there
    is replaced, file by file as its policy_config.json lists them, and nothing else is touched."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out: {out} is a file, not a folder")
    if not out.exists() or not any(out.iterdir()):
        return
    config = out / "policy_config.json"
    try:
        previous = json.loads(config.read_text()) if config.is_file() else {}
    except ValueError:
        previous = {}
    if not force or previous.get("made_by") != MADE_BY:
        raise ValueError(f"--out: {out} is not empty" + (" and holds no previous package" if force else "")
                         + "; choose another folder" + ("" if force else ", or --force to replace a previous package there"))
    for name in previous.get("files", []):
        if "/" not in name and name not in ("..", "."):
            (out / name).unlink(missing_ok=True)


def checkpoint_kind(folder: Path) -> str:
    """The policy kind a checkpoint folder's checkpoint.json names (read without torch: export runs on the core install)."""
    record = folder / "checkpoint.json"
    if not record.is_file():
        raise FileNotFoundError(f"--checkpoint: {folder} has no checkpoint.json")
    try:
        return str(json.loads(record.read_text())["architecture"]["kind"])
    except (json.JSONDecodeError, KeyError, TypeError):
        raise ValueError(f"--checkpoint: {record} names no architecture kind") from None


def export_package(checkpoint: Path, robots: int, out: Path, profile: str = "perfect", seed: int = 0,
                   r_comm_m: float | None = None, iterations: int = ITERATIONS, log_links: bool = False,
                   certificate: str = "joint", force: bool = False) -> Path:
    """Write the package folder ``out`` and ``out.zip``; returns the zip's path.

    ``log_links``: the package also writes every link decision into its metrics.json (tests compare them);
    ``certificate``: "joint" (one QP for the team, cvxopt) or "shares" (each robot's own, as the agents);
    ``force``: replace a previous package in ``out`` (only its own files; anything else there stays). A non-empty
    ``out`` is otherwise an error: export never deletes what it did not write."""
    if certificate not in CERTIFICATES:
        raise ValueError(f"--certificate: {certificate!r} is not one of {', '.join(CERTIFICATES)}")
    kind = checkpoint_kind(Path(checkpoint))
    if kind not in RUNTIME_KINDS:
        raise ValueError(f"--checkpoint: the package runs the numpy runtime of {', '.join(RUNTIME_KINDS)}, not {kind!r}")
    policy = load_checkpoint_policy(checkpoint)  # numpy only: export runs on the core install
    if not 1 <= robots <= 20:
        raise ValueError(f"--robots: the Robotarium runs 1 to 20 robots, not {robots}")
    r_comm_m = deployment_r_comm_m(Path(checkpoint)) if r_comm_m is None else r_comm_m
    rng = np.random.default_rng(seed)
    starts = initial_positions(rng, robots)
    headings = rng.uniform(-np.pi, np.pi, robots)
    goals = separated_points(rng, robots, (1.4, 0.7), 0.25)
    out = Path(out)
    _clear_previous_package(out, force)
    out.mkdir(parents=True, exist_ok=True)
    sources = package_sources()
    for name, text in sources.items():
        (out / name).write_text(text)
    shutil.copy2(Path(checkpoint) / "weights.npz", out / "weights.npz")
    config = {"robots": robots, "iterations": iterations,
              "period_iterations": policy_period_ticks(policy.dt_s * policy.time_scale, CONTROL_PERIOD_S),
              "log_links": log_links, "certificate": certificate,
              "goal_reached_m": GOAL_REACHED_M, "goals": goals.tolist(),
              "initial_conditions": np.vstack([starts.T, headings]).tolist(), "profile": load_profile(profile).as_dict(),
              "seed": seed, "r_comm_m": r_comm_m, "checkpoint": str(checkpoint), "made_by": MADE_BY,
              "files": sorted([*sources, "weights.npz", "policy_config.json", "README.md"])}
    (out / "policy_config.json").write_text(json.dumps(config, indent=2) + "\n")
    (out / "README.md").write_text(
        f"# pH-MARL on the Robotarium ({robots} robots)\n\nMain file: `main.py`. Upload every file of this folder "
        f"(not `rps`). It runs {iterations} iterations ({iterations * CONTROL_PERIOD_S:.1f} s), each robot on its own "
        f"view with the `{config['profile']['name']}` impairment profile, through a barrier certificate (cvxopt), "
        f"and writes `metrics.json` to the working directory. Made by phmarl-testbed from `{checkpoint}`.\n")
    archive = out.with_name(out.name + ".zip")
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as package_zip:
        for name in config["files"]:
            package_zip.write(out / name, arcname=name)
    return archive

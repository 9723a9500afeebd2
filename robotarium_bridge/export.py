"""``phmarl export``: a policy checkpoint as a Robotarium submission (a folder and a zip of it).

The package: ``main.py`` (written from robotarium_bridge/main_template.py against the current API:
keyword-only constructor with a plain int, ``show_figure=True``, explicit initial conditions 0.45 m
apart and 0.2 m inside the walls, a fixed number of iterations, ``get_poses()`` once per ``step()``,
``debug()`` with the older ``call_at_scripts_end()`` as fallback), ``policy_config.json`` (team size,
goals, initial conditions, impairment profile, seed), ``weights.npz``, the testbed's modules the
script needs (``shipped_modules``: what main.py imports of the project, and what those import, read
from the sources: the robot runtime controllers/robot_runtime.py and the receiving end of the
impairment layer) and a README. It never ships ``rps``.
"""

from __future__ import annotations

import ast
import json
import shutil
from pathlib import Path

import numpy as np

from bus.impairment.profile_files import load_profile
from controllers.checkpoint import load_checkpoint
from controllers.robot_runtime import (CERTIFICATES, CONTROL_PERIOD_S, GOAL_REACHED_M, deployment_r_comm_m,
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
    return path / "__init__.py" if path.is_dir() else path.with_suffix(".py")


def shipped_modules(entry: Path = MAIN_TEMPLATE) -> list[Path]:
    """Every project source file ``entry`` imports, directly or through another (with the ``__init__.py`` of each
    package on the way), relative to the project root, sorted."""
    found: set[Path] = set()
    pending = [Path(entry)]
    while pending:
        tree = ast.parse(pending.pop().read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and not node.level:  # the module, or a submodule
                names = [node.module, *(f"{node.module}.{alias.name}" for alias in node.names)]
            else:
                continue
            for module in names:
                parts = module.split(".")
                for depth in range(1, len(parts) + 1):
                    source = _module_file(".".join(parts[:depth]))
                    if source is not None and source.is_file() and source not in found:
                        found.add(source)
                        pending.append(source)
    return sorted(path.relative_to(ROOT) for path in found)


def export_package(checkpoint: Path, robots: int, out: Path, profile: str = "perfect", seed: int = 0,
                   r_comm_m: float | None = None, iterations: int = ITERATIONS, log_links: bool = False,
                   certificate: str = "joint") -> Path:
    """Write the package folder ``out`` and ``out.zip``; returns the zip's path.

    ``log_links``: the package also writes every link decision into its metrics.json (tests compare them);
    ``certificate``: "joint" (one QP for the team, cvxopt) or "shares" (each robot's own, as the agents)."""
    if certificate not in CERTIFICATES:
        raise ValueError(f"--certificate: {certificate!r} is not one of {', '.join(CERTIFICATES)}")
    loaded = load_checkpoint(checkpoint)
    if loaded.architecture.kind != "phmarl":
        raise ValueError(f"--checkpoint: the package runs the numpy runtime of pH-MARL, not {loaded.architecture.kind!r}")
    if not 1 <= robots <= 20:
        raise ValueError(f"--robots: the Robotarium runs 1 to 20 robots, not {robots}")
    r_comm_m = deployment_r_comm_m(Path(checkpoint)) if r_comm_m is None else r_comm_m
    rng = np.random.default_rng(seed)
    starts = initial_positions(rng, robots)
    headings = rng.uniform(-np.pi, np.pi, robots)
    goals = separated_points(rng, robots, (1.4, 0.7), 0.25)
    out = Path(out)
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    for relative in shipped_modules():
        (out / relative).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / relative, out / relative)
    shutil.copy2(MAIN_TEMPLATE, out / "main.py")
    shutil.copy2(loaded.weights_path, out / "weights.npz")
    config = {"robots": robots, "iterations": iterations,
              "period_iterations": policy_period_ticks(loaded.architecture.dt_s * loaded.architecture.time_scale,
                                                       CONTROL_PERIOD_S),
              "log_links": log_links, "certificate": certificate,
              "goal_reached_m": GOAL_REACHED_M, "goals": goals.tolist(),
              "initial_conditions": np.vstack([starts.T, headings]).tolist(), "profile": load_profile(profile).as_dict(),
              "seed": seed, "r_comm_m": r_comm_m, "checkpoint": str(checkpoint)}
    (out / "policy_config.json").write_text(json.dumps(config, indent=2) + "\n")
    (out / "README.md").write_text(
        f"# pH-MARL on the Robotarium ({robots} robots)\n\nMain file: `main.py`. Upload every file of this folder "
        f"(not `rps`). It runs {iterations} iterations ({iterations * CONTROL_PERIOD_S:.1f} s), each robot on its own "
        f"view with the `{config['profile']['name']}` impairment profile, through a barrier certificate (cvxopt), "
        f"and writes `metrics.json` to the working directory. Made by phmarl-testbed from `{checkpoint}`.\n")
    archive = shutil.make_archive(str(out), "zip", root_dir=out)
    return Path(archive)

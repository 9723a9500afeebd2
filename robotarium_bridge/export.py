"""``phmarl export``: a policy checkpoint as a Robotarium submission (a folder and a zip of it).

The package: ``main.py`` (written from robotarium_bridge/main_template.py against the current API:
keyword-only constructor with a plain int, ``show_figure=True``, explicit initial conditions 0.45 m
apart and 0.2 m inside the walls, a fixed number of iterations, ``get_poses()`` once per ``step()``,
``debug()`` with the older ``call_at_scripts_end()`` as fallback), ``policy_config.json`` (team size,
goals, initial conditions, impairment profile, seed), ``weights.npz``, the testbed's numpy-only
modules the script imports (the numpy runtime and three rounds, the impairment layer, the unicycle
mapping and barrier certificates) and a README. It imports numpy, and cvxopt for the certificate,
nothing else, and never ships ``rps``.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from agents.agent import policy_period_ticks
from agents.experiment import deployment_r_comm_m
from bus.impairment.profile import load_profile
from controllers.checkpoint import load_checkpoint
from controllers.rollout import GOAL_REACHED_M
from configuration import ConfigError
from world.contract import separated_points

ROOT = Path(__file__).resolve().parents[1]
SHIPPED_MODULES = ("agents/__init__.py", "agents/wire.py", "agents/impaired_delivery.py", "bus/__init__.py",
                   "bus/codec.py", "bus/impairment", "configuration/__init__.py", "controllers/__init__.py",
                   "controllers/numpy_runtime.py", "controllers/three_rounds.py", "robotarium_bridge/__init__.py",
                   "robotarium_bridge/unicycle_mapping.py", "robotarium_bridge/barrier_certificates.py",
                   "world/__init__.py", "world/gternal.py")
ITERATIONS = 1800
"""59.4 s of experiment: with the drive to start it stays far inside the 900 s limit."""
ROBOTARIUM_STEP_S = 0.033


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


def export_package(checkpoint: Path, robots: int, out: Path, profile: str = "perfect", seed: int = 0,
                   r_comm_m: float | None = None, iterations: int = ITERATIONS) -> Path:
    """Write the package folder ``out`` and ``out.zip``; returns the zip's path."""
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
    for relative in SHIPPED_MODULES:
        source = ROOT / relative
        if source.is_dir():
            shutil.copytree(source, out / relative, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            (out / relative).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, out / relative)
    shutil.copy2(ROOT / "robotarium_bridge" / "main_template.py", out / "main.py")
    shutil.copy2(loaded.weights_path, out / "weights.npz")
    config = {"robots": robots, "iterations": iterations,
              "period_iterations": policy_period_ticks(loaded.architecture.dt_s, ROBOTARIUM_STEP_S),
              "goal_reached_m": GOAL_REACHED_M, "goals": goals.tolist(),
              "initial_conditions": np.vstack([starts.T, headings]).tolist(), "profile": load_profile(profile).as_dict(),
              "seed": seed, "r_comm_m": r_comm_m, "checkpoint": str(checkpoint)}
    (out / "policy_config.json").write_text(json.dumps(config, indent=2) + "\n")
    (out / "README.md").write_text(
        f"# pH-MARL on the Robotarium ({robots} robots)\n\nMain file: `main.py`. Upload every file of this folder "
        f"(not `rps`). It runs {iterations} iterations ({iterations * ROBOTARIUM_STEP_S:.1f} s), each robot on its own "
        f"view with the `{config['profile']['name']}` impairment profile, through a barrier certificate (cvxopt), "
        f"and writes `metrics.json` to the working directory. Made by phmarl-testbed from `{checkpoint}`.\n")
    archive = shutil.make_archive(str(out), "zip", root_dir=out)
    return Path(archive)

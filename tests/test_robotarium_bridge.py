"""Robotarium packages: what export writes, what the stand-in checks, what rehearsal concludes."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from robotarium_bridge.export import export_package
from robotarium_bridge.rehearse import STANDIN, rehearse_package

ROOT = Path(__file__).resolve().parents[1]
SERVER_PACKAGES = {"numpy", "scipy", "cvxopt", "matplotlib"}
sys.path.insert(0, str(STANDIN))
from rps.robotarium import Robotarium  # noqa: E402  (the stand-in, as rehearsal puts it on the path)


@pytest.fixture(scope="module")
def package(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("export") / "package"
    export_package(ROOT / "checkpoints" / "robotarium_navigation", 3, out, profile="paper", seed=1, iterations=300)
    return out


def imported_top_levels(folder: Path) -> set[str]:
    names = set()
    for path in folder.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return names


def test_package_holds_the_script_the_weights_the_config_and_a_zip(package):
    for name in ("main.py", "weights.npz", "policy_config.json", "README.md", "controllers/numpy_runtime.py"):
        assert (package / name).is_file(), name
    assert not (package / "rps").exists()
    with zipfile.ZipFile(package.with_suffix(".zip")) as archive:
        assert "main.py" in archive.namelist()
    config = json.loads((package / "policy_config.json").read_text())
    starts = np.array(config["initial_conditions"])[:2].T
    gaps = np.linalg.norm(starts[:, None] - starts[None], axis=-1) + np.eye(3) * 9
    assert gaps.min() >= 0.45 and np.abs(starts[:, 0]).max() <= 1.4 and np.abs(starts[:, 1]).max() <= 0.8


@pytest.mark.parametrize("seed", range(12))
def test_twenty_robots_always_get_initial_conditions_0_45_m_apart_inside_the_walls(seed):
    from robotarium_bridge.export import initial_positions

    points = initial_positions(np.random.default_rng(seed), 20)
    gaps = np.linalg.norm(points[:, None] - points[None], axis=-1) + np.eye(20) * 9
    assert gaps.min() >= 0.45 and np.abs(points[:, 0]).max() <= 1.4 and np.abs(points[:, 1]).max() <= 0.8


def test_package_imports_only_what_the_servers_offer(package):
    own = {p.name for p in package.iterdir() if p.is_dir()}
    lazily_imported_in_the_testbed_only = {"casadi"}
    outside = imported_top_levels(package) - own - set(sys.stdlib_module_names) - SERVER_PACKAGES - {"rps"}
    assert outside <= lazily_imported_in_the_testbed_only, outside
    text = (package / "controllers" / "barrier_certificates.py").read_text()
    assert "\nimport casadi" not in text  # casadi only inside the testbed's solver function


def test_main_script_uses_the_current_api(package):
    text = (package / "main.py").read_text()
    assert "Robotarium(number_of_robots=N, show_figure=True" in text
    assert "r.debug()" in text and "r.call_at_scripts_end()" in text
    assert text.count("get_poses()") == 1


def test_rehearsed_package_is_accepted_without_errors(package):
    report = rehearse_package(package)
    assert report["accepted"], report
    assert report["robots_too_close"] == report["robots_outside_boundaries"] == report["exceeded_actuator_limits"] == 0
    assert 0.0 <= report["success_rate"] <= 1.0 and report["iterations"] == 300
    assert report["duration_s"] < 900


def test_rehearse_command_fails_for_a_package_the_robotarium_would_reject(tmp_path):
    (tmp_path / "main.py").write_text(
        "import numpy as np\nimport rps.robotarium as robotarium\n"
        "r = robotarium.Robotarium(number_of_robots=2, show_figure=True, "
        "initial_conditions=np.array([[0.0, 0.1], [0.0, 0.0], [0.0, 3.14]]))\n"
        "for _ in range(10):\n    r.get_poses()\n    r.set_velocities(np.arange(2), np.zeros((2, 2)))\n    r.step()\n"
        "import json\njson.dump({'success_rate': 0.0}, open('metrics.json', 'w'))\nr.debug()\n")
    completed = subprocess.run([sys.executable, "-m", "agents.cli", "rehearse", str(tmp_path), "--json"], cwd=ROOT,
                               capture_output=True, text=True, timeout=120)
    assert completed.returncode == 1
    report = json.loads(completed.stdout)
    assert not report["accepted"] and report["robots_too_close"] == 10


def standin(n: int = 2, poses=None) -> Robotarium:
    poses = np.array([[-0.5, 0.5], [0.0, 0.0], [0.0, 0.0]]) if poses is None else np.asarray(poses)
    return Robotarium(number_of_robots=n, show_figure=False, initial_conditions=poses)


def test_standin_allows_get_poses_once_per_step():
    r = standin()
    r.get_poses()
    with pytest.raises(RuntimeError, match="once per step"):
        r.get_poses()


def test_standin_wants_a_plain_int_and_explicit_initial_conditions():
    with pytest.raises(TypeError):
        Robotarium(number_of_robots=np.int64(2), initial_conditions=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="initial_conditions"):
        Robotarium(number_of_robots=2)


def test_standin_clips_each_wheel_and_counts_the_overrun():
    r = standin(1, [[0.0], [0.0], [0.0]])
    r.get_poses()
    r.set_velocities(np.arange(1), np.array([[0.2], [3.0]]))
    r.step()
    assert r.errors["actuator"] == 1
    # the right wheel was clipped to 12.5 rad/s, the left kept: the arc bends
    left, right = (0.2 - 3.0 * 0.055) / 0.016, 12.5
    expected_v = 0.016 * (left + right) / 2
    assert r.poses[0, 0] == pytest.approx(0.033 * expected_v, rel=1e-6)


def test_standin_counts_boundary_errors():
    r = standin(1, [[1.599], [0.0], [0.0]])
    r.get_poses()
    r.set_velocities(np.arange(1), np.array([[0.2], [0.0]]))
    r.step()
    assert r.errors["boundary"] == 1
    assert not r.verdict()["accepted"]


def test_rehearsal_in_the_pybullet_world_runs_the_same_package_with_physics(package):
    kinematic, physical = rehearse_package(package), rehearse_package(package, backend="pybullet")
    assert physical["accepted"], physical
    assert physical["robots_too_close"] == physical["robots_outside_boundaries"] == 0
    assert physical["metrics"]["final_distance_m"] != kinematic["metrics"]["final_distance_m"]  # PyBullet moved them
    assert np.allclose(physical["metrics"]["final_distance_m"], kinematic["metrics"]["final_distance_m"], atol=0.1)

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
from robotarium_bridge.rehearse import rehearse_package
from robotarium_bridge.server_env import SERVER_LIBRARIES, SERVER_PYTHON, find_server_python

ROOT = Path(__file__).resolve().parents[1]
SERVER_PYTHON_FOUND = find_server_python()
needs_server_python = pytest.mark.skipif(SERVER_PYTHON_FOUND is None,
                                         reason=f"no Python {SERVER_PYTHON} here (pyenv prefix {SERVER_PYTHON}, "
                                                f"python{SERVER_PYTHON}, PHMARL_ROBOTARIUM_PYTHON)")


@pytest.fixture(scope="module")
def package(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("export") / "package"
    export_package(ROOT / "checkpoints" / "robotarium_navigation", 3, out, profile="paper", seed=1, iterations=300)
    return out


def imported_modules(folder: Path) -> dict[str, set[str]]:
    """Every module any shipped file imports, anywhere (functions and branches too), by top-level name -> files."""
    names: dict[str, set[str]] = {}
    for path in folder.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                found = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                assert node.level == 0, f"{path.name}: relative import"
                found = [node.module]
            elif isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", "")) in (
                    "import_module", "__import__"):
                found = [arg.value for arg in node.args[:1] if isinstance(arg, ast.Constant)] or ["<dynamic import>"]
            else:
                continue
            for module in found:
                names.setdefault(module.split(".")[0], set()).add(path.name)
    return names


def server_standard_library() -> set[str]:
    """The standard library's top-level modules in the servers' Python (3.11's minus what 3.11 added, without one)."""
    if SERVER_PYTHON_FOUND is not None:
        listed = subprocess.run([str(SERVER_PYTHON_FOUND), "-c", "import sys; print(' '.join(sys.stdlib_module_names))"],
                                capture_output=True, text=True, timeout=60, check=True)
        return set(listed.stdout.split())
    return set(sys.stdlib_module_names) - {"tomllib"}


def test_package_is_a_flat_folder_of_files_and_a_zip_of_them(package):
    for name in ("main.py", "weights.npz", "policy_config.json", "README.md", "controllers_numpy_runtime.py",
                 "controllers_robot_runtime.py", "bus_impairment_receiver.py"):
        assert (package / name).is_file(), name
    assert [p.name for p in package.iterdir() if not p.is_file()] == []
    with zipfile.ZipFile(package.with_suffix(".zip")) as archive:
        names = archive.namelist()
    assert "main.py" in names and all("/" not in name for name in names)
    assert sorted(names) == sorted(p.name for p in package.iterdir())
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


def test_every_shipped_file_imports_only_what_the_servers_have(package):
    own = {p.stem for p in package.glob("*.py")}
    offered = server_standard_library() | set(SERVER_LIBRARIES) | own | {"rps"}
    imported = imported_modules(package)
    outside = {name: files for name, files in imported.items() if name not in offered}
    assert outside == {}, f"not on the Robotarium's servers: {outside}"
    assert not {"tomllib", "casadi", "torch", "vmas", "zenoh", "pybullet", "mcap"} & set(imported)
    assert {"numpy", "cvxopt", "rps"} <= set(imported)  # the scan sees imports at all


def test_a_package_built_from_the_current_source_names_no_project_package(package):
    project_packages = {"agents", "bus", "configuration", "controllers", "robotarium_bridge", "world"}
    imported = imported_modules(package)
    assert not (project_packages - {"configuration"}) & set(imported)
    assert imported.get("configuration", set()) <= {p.name for p in package.glob("*.py")}  # the flat configuration.py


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
    assert report["initialization_iterations"] > 100  # driven from the charger slots first
    assert report["total_iterations"] == report["initialization_iterations"] + 300
    assert report["duration_s"] == pytest.approx(report["total_iterations"] * 0.033)


@pytest.mark.integration
@needs_server_python
def test_the_rehearsal_runs_the_package_in_the_servers_python_with_their_libraries(package):
    report = rehearse_package(package)
    assert report["python"].startswith(f"{SERVER_PYTHON}.") and report["environment"] == "server", report
    assert report["libraries"] == SERVER_LIBRARIES
    assert report["accepted"], report


@pytest.mark.integration
def test_the_project_environment_rehearses_with_this_python(package):
    report = rehearse_package(package, environment="project")
    assert report["python"] == ".".join(map(str, sys.version_info[:3])) and report["environment"] == "project"


@needs_server_python
def test_a_package_that_needs_python_3_11_fails_its_rehearsal(tmp_path):
    (tmp_path / "main.py").write_text("import tomllib\n")
    report = rehearse_package(tmp_path)
    assert not report["accepted"] and "tomllib" in report["error"]


@pytest.mark.integration
def test_the_same_seed_rehearses_the_same_way_and_another_seed_differently(package):
    first, again, other = (rehearse_package(package, seed=seed) for seed in (3, 3, 4))
    assert first["initialization_iterations"] == again["initialization_iterations"]
    assert first["metrics"] == again["metrics"]
    assert other["initialization_iterations"] != first["initialization_iterations"]


def test_rehearse_command_fails_for_a_package_the_robotarium_would_reject(tmp_path):
    (tmp_path / "main.py").write_text(  # two robots reach their start, then drive head-on into each other
        "import json\nimport numpy as np\nimport rps.robotarium as robotarium\n"
        "r = robotarium.Robotarium(number_of_robots=2, show_figure=True, sim_in_real_time=False, "
        "initial_conditions=np.array([[-0.3, 0.3], [0.0, 0.0], [0.0, 3.14159]]))\n"
        "for _ in range(60):\n    r.get_poses()\n    r.set_velocities(np.arange(2), np.array([[0.15, 0.15], [0.0, 0.0]]))\n"
        "    r.step()\n"
        "json.dump({'success_rate': 0.0}, open('metrics.json', 'w'))\nr.debug()\n")
    completed = subprocess.run([sys.executable, "-m", "agents.cli", "rehearse", str(tmp_path), "--json"], cwd=ROOT,
                               capture_output=True, text=True, timeout=300)
    assert completed.returncode == 1, completed.stderr
    report = json.loads(completed.stdout)
    assert not report["accepted"] and report["robots_too_close"] > 0 and report["errors"]["robots_too_close"] > 0
    assert report["iterations"] == 60


@pytest.mark.integration
def test_rehearsal_in_the_pybullet_world_runs_the_same_package_with_physics(package):
    kinematic, physical = rehearse_package(package), rehearse_package(package, backend="pybullet")
    assert physical["accepted"], physical
    assert physical["robots_too_close"] == physical["robots_outside_boundaries"] == 0
    assert physical["metrics"]["final_distance_m"] != kinematic["metrics"]["final_distance_m"]  # PyBullet moved them
    assert np.allclose(physical["metrics"]["final_distance_m"], kinematic["metrics"]["final_distance_m"], atol=0.1)

"""The core install on the Pythons of robot computers (3.10: ROS 2 Humble; 3.12: Jazzy, Kilted; 3.13: laptops).

For each, a venv with the core dependencies only (tests/light_install.py; no torch, VMAS or PyBullet): the wheel
installs there, ``phmarl export`` of a shipped checkpoint works, a command that needs an extra says which in one line,
``phmarl ros2-driver`` drives a run's ROS 2 robots (behind the bridge and on rmw_zenoh), and one run spans all of them: its owner (router, world, recorder,
robot 0) on this Python 3.11, robots 1, 2 and 3 as agent hosts on 3.10, 3.12 and 3.13, each host its own network
namespace, with the metrics of the same run on one host. Skipped, with the reason, where this machine lacks one of
those Pythons (or, for the run, network namespaces).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.light_install import REPO, checkout_environment, core_venv
from tests.test_ros2_driver import drive_ros2_robots
from tests.test_several_hosts import Hosts, assert_equal_to_one_host, namespaces_unavailable, write_experiments

pytestmark = pytest.mark.integration  # venvs of other Python versions: make test-all

VERSIONS = ("3.10", "3.12", "3.13")
HEAVY = ("torch", "vmas", "pybullet", "matplotlib", "scipy", "distributed", "tensorboard", "casadi")


@pytest.fixture(scope="module", params=VERSIONS)
def core_python(request) -> Path:
    python = core_venv(request.param)
    if python is None:
        pytest.skip(f"no Python {request.param} on this machine (pyenv prefix {request.param}, python{request.param})")
    return python


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    dist = tmp_path_factory.mktemp("dist")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", str(REPO), "-w",
                    str(dist)], check=True, capture_output=True, timeout=300)
    return next(dist.glob("phmarl_testbed-*.whl"))


def run(python: Path, *arguments: str, cwd: Path = REPO, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([str(python), *arguments], capture_output=True, text=True, cwd=cwd, timeout=timeout,
                          env=checkout_environment())


def test_the_wheel_installs_on_the_core_venv_without_another_package(core_python, wheel, tmp_path):
    resolved = subprocess.run([str(core_python), "-m", "pip", "install", "--dry-run", "--no-index",
                               "--disable-pip-version-check", str(wheel)], capture_output=True, text=True, cwd=tmp_path,
                              timeout=300)  # not from the checkout: its egg-info would read as installed
    assert resolved.returncode == 0, resolved.stderr[-2000:]
    assert "Would install phmarl-testbed" in resolved.stdout, resolved.stdout


def test_the_core_venv_has_none_of_the_heavy_libraries(core_python):
    probe = "import importlib.util, json; print(json.dumps({m: importlib.util.find_spec(m) is not None for m in %r}))"
    found = json.loads(run(core_python, "-c", probe % (HEAVY,)).stdout)
    assert not any(found.values()), found


def test_export_of_a_shipped_checkpoint_works_on_the_core_install(core_python, tmp_path):
    done = run(core_python, "-m", "agents.cli", "export", "checkpoints/robotarium_learned_heard_pairs", "--robots", "4", "--out",
               str(tmp_path / "package"), "--json")
    assert done.returncode == 0, done.stderr[-2000:]
    config = json.loads((tmp_path / "package" / "policy_config.json").read_text())
    assert config["robots"] == 4 and (tmp_path / "package" / "weights.npz").is_file()


def test_a_command_that_needs_an_extra_names_it_in_one_line(core_python):
    done = run(core_python, "-m", "agents.cli", "train", "experiments/train/navigation.toml")
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "the [train] extra" in done.stderr, done.stderr


@pytest.mark.parametrize("transport", ["bridge", "rmw_zenoh"])
def test_the_ros2_driver_drives_a_run_from_the_core_install(core_python, tmp_path, transport):
    ended = drive_ros2_robots(tmp_path, str(core_python), ticks=120, transport=transport)
    assert ended["metrics"]["ticks"] == 120 and ended["driver"]["ticks"] == 120
    assert min(ended["ros_side"]["twists_received"][:2]) > 20  # robot 2's mocap may time out on a busy machine
    assert sum(ended["ros_side"].get("twists_refused", [])) == 0  # rmw_zenoh: every attachment deserialized


# ----- one run over four Pythons ---------------------------------------------------------------------------------
ROBOTS, TICKS = 4, 120
EXPERIMENT = (f'run = "mixed"\nrobots = {ROBOTS}\nprofile = "paper"\nseed = 3\nr_comm_m = 0.75\n'
              f'[world]\nbackend = "kinematic"\nticks = {TICKS}\nplacement_half_extent_m = [0.6, 0.4]\n'
              f'start_separation_m = 0.24\n')


@pytest.fixture(scope="module")
def mixed_run(tmp_path_factory) -> dict:
    """Four hosts as network namespaces (tests/test_several_hosts.py), a mutual-TLS bus: host A the owner on this
    Python, B, C and D one agent each on 3.10, 3.12 and 3.13."""
    reason = namespaces_unavailable()
    if reason:
        pytest.skip(reason)
    pythons = {version: core_venv(version) for version in VERSIONS}
    missing = [version for version, python in pythons.items() if python is None]
    if missing:
        pytest.skip(f"no Python {', '.join(missing)} on this machine")
    folder = tmp_path_factory.mktemp("mixed")
    hosts = Hosts()
    processes: list[subprocess.Popen] = []
    try:
        write_experiments(folder, hosts.address("a"), EXPERIMENT, ROBOTS)
        host = ["-m", "agents.cli", "host", "exp.toml"]
        environment = checkout_environment(PHMARL_RUNS=str(folder / "runs"))
        owner = hosts.start("a", [*host, "--role", "router", "--role", "world", "--role", "recorder", "--role", "agents",
                                  "--robots", "0", "--json"], folder, folder / "a.log", environment=environment)
        processes.append(owner)
        for robot, (name, (version, python)) in enumerate(zip("bcd", pythons.items()), start=1):
            processes.append(hosts.start(name, [*host, "--role", "agents", "--robots", str(robot)], folder,
                                         folder / f"{name}-py{version}.log", python=str(python), environment=environment))
        owner.wait(timeout=300)
        codes = [process.wait(timeout=60) for process in processes]
        lines = [line for line in (folder / "a.log").read_text().splitlines() if line.startswith("{")]
        assert lines, (folder / "a.log").read_text()[-3000:]
        return {"folder": folder, "metrics": json.loads(lines[-1]), "codes": codes}
    finally:
        for process in processes:
            if process.poll() is None:
                process.kill()
        hosts.remove()


def test_a_run_over_python_3_10_to_3_13_completes_with_every_host_ending_cleanly(mixed_run):
    assert mixed_run["codes"] == [0, 0, 0, 0], mixed_run["codes"]
    assert mixed_run["metrics"]["problems"] == [] and mixed_run["metrics"]["failed_robots"] == []
    assert mixed_run["metrics"]["ticks"] == TICKS


def test_a_run_over_python_3_10_to_3_13_equals_the_run_on_one_host(mixed_run, tmp_path):
    from agents.launcher import run_cosim

    single = run_cosim(mixed_run["folder"] / "single.toml", {}, out=open(os.devnull, "w"), runs_root=tmp_path)
    assert_equal_to_one_host(mixed_run["metrics"], single)

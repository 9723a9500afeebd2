"""A regular install: the wheel, in a venv of its own, runs a co-simulation from a folder outside the project."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration  # a wheel built and installed into its own venv: make test-all

ROOT = Path(__file__).resolve().parents[1]
NOT_SOURCES = shutil.ignore_patterns(".git", ".venv", "runs", "build", "*.egg-info", "__pycache__", ".pytest_cache")


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """A fresh venv with only the project's wheel installed; its dependencies are this environment's (a .pth
    entry to its site-packages, whose .pth files, this checkout's editable install among them, are not run)."""
    work = tmp_path_factory.mktemp("install")
    source = work / "source"
    shutil.copytree(ROOT, source, ignore=NOT_SOURCES)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", str(source),
                    "-w", str(work / "dist")], check=True, capture_output=True, timeout=300)
    wheel = next((work / "dist").glob("phmarl_testbed-*.whl"))
    environment = work / "venv"
    venv.create(environment, with_pip=False)
    python = environment / "bin" / "python"
    purelib = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                                  check=True, capture_output=True, text=True).stdout.strip())
    (purelib / "dependencies.pth").write_text(sysconfig.get_path("purelib") + "\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "-q", str(wheel)],
                   check=True, capture_output=True, timeout=300)
    return environment


def test_the_wheel_holds_every_module_and_data_file_a_run_needs(installed):
    python = installed / "bin" / "python"
    probe = ("import bus.impairment.receiver, world.scenarios, robotarium_bridge.standin.rps.robotarium as r, "
             "controllers.robot_runtime as c, json; from bus.impairment.profile_files import builtin_profiles; "
             "from configuration import project_path; "
             "print(json.dumps({'runtime': c.__file__, 'standin': r.__file__, 'profiles': builtin_profiles(), "
             "'checkpoint': str(project_path('checkpoints/robotarium_learned_heard_pairs'))}))")
    found = json.loads(subprocess.run([str(python), "-c", probe], cwd=installed, check=True, capture_output=True,
                                      text=True).stdout)
    assert all(str(installed) in found[key] for key in ("runtime", "standin", "checkpoint")), found
    assert {"paper", "perfect", "silent"} <= set(found["profiles"])
    assert (Path(found["checkpoint"]) / "weights.npz").is_file()


def test_an_installed_phmarl_runs_a_cosimulation_from_another_folder(installed, tmp_path):
    completed = subprocess.run([str(installed / "bin" / "phmarl"), "cosim", "--robots", "4", "--backend", "kinematic",
                                "--ticks", "100", "--json"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, completed.stderr[-3000:]
    metrics = json.loads(completed.stdout)
    run_dir = Path(metrics["run_dir"])
    assert run_dir.is_relative_to(tmp_path / "runs" / "cosim")
    assert (run_dir / "metrics.json").is_file() and (run_dir / "run.mcap").is_file()
    assert metrics["ticks"] == 100 and metrics["failed_robots"] == [] and metrics["deadline_misses"] == 0
    agents = json.loads((run_dir / "metrics.json").read_text())["agents"]
    assert len(agents) == 4 and all(agent["ticks"] >= 100 and not agent["torch_loaded"] for agent in agents)


def test_the_wheel_holds_every_shipped_experiment_and_checkpoint_file(installed):
    python = installed / "bin" / "python"
    purelib = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                                  check=True, capture_output=True, text=True).stdout.strip())
    for folder, pattern in (("experiments", "*.toml"), ("checkpoints", "*.*")):
        shipped = {p.relative_to(ROOT) for p in (ROOT / folder).rglob(pattern) if "__pycache__" not in p.parts}
        installed_files = {p.relative_to(purelib) for p in (purelib / folder).rglob(pattern) if "__pycache__" not in p.parts}
        assert shipped and shipped <= installed_files, sorted(map(str, shipped - installed_files))[:10]

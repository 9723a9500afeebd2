"""A study's cells on a real Dask scheduler with two workers (each its own process, on loopback)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from agents.sweep import load_study, run_study
from bus.session import free_tcp_endpoint
from configuration import ConfigError
from tests.test_sweep import assert_resumes_without_rerunning, checkpoint, write_study  # noqa: F401  (the policy fixture)

pytestmark = pytest.mark.integration  # a real Dask scheduler and workers: make test-all

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory):
    """tcp://127.0.0.1:PORT of a `dask scheduler` process with two `dask worker` processes of one thread each."""
    folder = tmp_path_factory.mktemp("dask")
    address = "tcp://" + free_tcp_endpoint().removeprefix("tcp/")
    port = address.rsplit(":", 1)[1]
    dask = shutil.which("dask", path=str(Path(sys.executable).parent))
    env = {**os.environ, "PYTHONPATH": str(ROOT), "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    processes = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", port, "--no-dashboard"],
                                  cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=(folder / "scheduler.log").open("w"))]
    processes += [subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                                    "--host", "127.0.0.1", "--local-directory", str(folder / f"worker{i}")],
                                   cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                                   stderr=(folder / f"worker{i}.log").open("w")) for i in range(2)]
    from distributed import Client

    deadline = time.monotonic() + 60
    while True:
        try:
            with Client(address, timeout=5) as client:
                client.wait_for_workers(2, timeout=30)
            break
        except (OSError, TimeoutError):
            if time.monotonic() > deadline:
                raise
            time.sleep(0.5)
    yield address
    for process in processes:
        process.terminate()
    for process in processes:
        process.wait(timeout=20)


def test_a_study_on_a_scheduler_and_two_workers_gives_the_local_summary(tmp_path, checkpoint, scheduler):  # noqa: F811
    for side in ("local", "remote"):
        (tmp_path / side).mkdir()
    local, text = load_study(write_study(tmp_path / "local", checkpoint))
    run_study(local, text, tmp_path / "local" / "out", out=open(os.devnull, "w"))
    remote, text = load_study(write_study(tmp_path / "remote", checkpoint, f'scheduler = "{scheduler}"\n'))
    result = run_study(remote, text, tmp_path / "remote" / "out", out=open(os.devnull, "w"))
    assert result["finished"] == result["cells"] == 8
    assert (tmp_path / "remote" / "out" / "summary.csv").read_text() == (tmp_path / "local" / "out" / "summary.csv").read_text()
    assert (tmp_path / "remote" / "out" / "results.csv").read_text() == (tmp_path / "local" / "out" / "results.csv").read_text()


def test_a_study_on_a_scheduler_resumes_without_rerunning_finished_cells(tmp_path, checkpoint, scheduler):  # noqa: F811
    study, text = load_study(write_study(tmp_path, checkpoint, f'scheduler = "{scheduler}"\n'))
    assert_resumes_without_rerunning(study, text, tmp_path, kept=6)


def test_an_unreachable_scheduler_is_a_clear_error(tmp_path, checkpoint):  # noqa: F811
    address = "tcp://" + free_tcp_endpoint().removeprefix("tcp/")
    study, text = load_study(write_study(tmp_path, checkpoint, f'scheduler = "{address}"\n'))
    with pytest.raises(ConfigError, match="cannot reach the Dask scheduler"):
        run_study(study, text, tmp_path / "out", out=open(os.devnull, "w"))

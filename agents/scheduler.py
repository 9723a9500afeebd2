"""Jobs of a study run here, in local processes, or as tasks of a Dask scheduler: sweeps' cells, the tables' trainings.

Dask, not Ray: a pure-Python wheel from the registry, a scheduler and workers started with one command each
(``dask scheduler``, ``dask worker ADDRESS``), and tasks that are plain functions, which is what a job is. The
workers need the project installed. A job's result is recorded by the caller (this process) as each finishes, so
resuming works the same on a scheduler as locally.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from typing import Any

from configuration import ConfigError
from configuration.child_processes import terminate_with_parent

SCHEDULER_TIMEOUT_S = 10


def run_jobs(job: Callable[..., Any], arguments: Sequence[tuple], record: Callable[[Any], None], scheduler: str = "",
             workers: int = 1) -> None:
    """``record(job(*a))`` for every ``a`` in ``arguments``: on the Dask scheduler at ``scheduler`` when one is named,
    else here (``workers`` 1: one after the other in this process; more: that many spawned processes, which get
    SIGTERM when this process dies, however it dies, so that a killed study stops its jobs: a training saves its
    state and the next run resumes it). The workers write to this process's output; when its reader has gone too (a
    study piped into ``tee``, both killed), their progress falls silent instead of raising (configuration/progress.py),
    so that a training whose reader went first still saves when its SIGTERM comes: before, its next progress line
    raised BrokenPipeError and it exited unsaved (a cause that fits the lost saves once seen with two trainings
    stopped at once)."""
    if scheduler:
        _run_on_scheduler(scheduler, job, arguments, record)
    elif workers == 1:
        for args in arguments:
            record(job(*args))
    else:
        with ProcessPoolExecutor(workers, mp_context=get_context("spawn"), initializer=_start_pool_worker,
                                 initargs=(os.getpid(),)) as pool:
            for future in as_completed([pool.submit(_pool_job, job, *args) for args in arguments]):
                record(future.result())


PARENT_POLL_S = 0.2
_JOB_RUNNING = threading.Lock()


_PARENT_PID: int | None = None


def _start_pool_worker(parent_pid: int) -> None:
    """A pool worker's start: SIGTERM when the study's process dies (a training then saves its state and returns), and
    a watcher that ends an idle worker then: its queues stay open in the other workers, so waiting for the next job
    would wait for ever."""
    global _PARENT_PID
    _PARENT_PID = parent_pid
    terminate_with_parent()
    threading.Thread(target=_exit_when_orphaned, name="orphan-watch", daemon=True).start()


def _orphaned() -> bool:
    return os.getppid() != _PARENT_PID


def _exit_when_orphaned() -> None:
    while not _orphaned():
        time.sleep(PARENT_POLL_S)
    with _JOB_RUNNING:  # the job that got SIGTERM finishes first
        os._exit(1)


def _pool_job(job: Callable[..., Any], *args: Any) -> Any:
    """``job(*args)``, unless the study's process has died: then the worker ends instead of taking the next job queued
    (it would run unheard, and the watcher would wait for it)."""
    with _JOB_RUNNING:
        if _orphaned():
            os._exit(1)
        return job(*args)


def _run_on_scheduler(address: str, job: Callable[..., Any], arguments: Sequence[tuple],
                      record: Callable[[Any], None]) -> None:
    from distributed import Client, as_completed as finished_in_turn

    try:
        client = Client(address, timeout=SCHEDULER_TIMEOUT_S)
    except (OSError, TimeoutError) as error:
        raise ConfigError(f"scheduler: cannot reach the Dask scheduler at {address!r} ({error})") from None
    with client:
        futures = [client.submit(job, *args, pure=False) for args in arguments]
        for future in finished_in_turn(futures):
            record(future.result())

"""Shared fixtures: float64 policies with random weights, random teams and random interaction graphs."""

from __future__ import annotations

import os
from pathlib import Path

# One compute thread per process, for this process and the ones it starts: the suite runs on 2 cores beside its own
# subprocesses (agents, worlds, trainings), and an intra-op pool whose threads spin for cores that are taken is slow
# (beside one busy loop, a VMAS evaluation test took 243-249 s with torch's 2 threads and 9-10 s with 1, alternated in
# one session, 2026-12-23). Set before numpy and torch load their thread pools (configuration/threads.py says the same
# of the project's own child processes).
from configuration.threads import ONE_BLAS_THREAD

for _variable, _count in ONE_BLAS_THREAD.items():
    os.environ.setdefault(_variable, _count)

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402

torch.set_num_threads(1)

from controllers.actor import SquashedGaussianActor
from controllers.architecture import PolicyArchitecture
from controllers.checkpoint import save_checkpoint
from controllers.numpy_runtime import PolicyRuntime


@pytest.fixture
def float64():
    previous = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    yield
    torch.set_default_dtype(previous)


ROBOTARIUM_DYNAMICS = {"dt_s": 0.099, "drag_per_step": 0.2475, "max_speed_m_s": 0.15}
"""A random policy's architecture on the Robotarium's dynamics: three 0.033 s loops per step, its drag, 0.15 m/s."""


def random_actor(kind: str = "phmarl", seed: int = 0, **architecture) -> SquashedGaussianActor:
    torch.manual_seed(seed)
    return SquashedGaussianActor(PolicyArchitecture(kind=kind, **architecture)).to(torch.float64)


def random_states(n_robots: int, batch: int = 1, seed: int = 0, n_extra: int = 0, half_width_m: float = 1.0) -> torch.Tensor:
    """(batch, n, 6 + n_extra) states: positions and goals in the square, momenta ~ N(0, 0.5^2)."""
    generator = torch.Generator().manual_seed(seed)
    q = (torch.rand(batch, n_robots, 2, generator=generator, dtype=torch.float64) * 2 - 1) * half_width_m
    p = 0.5 * torch.randn(batch, n_robots, 2, generator=generator, dtype=torch.float64)
    g = (torch.rand(batch, n_robots, 2, generator=generator, dtype=torch.float64) * 2 - 1) * half_width_m
    c = torch.randn(batch, n_robots, n_extra, generator=generator, dtype=torch.float64)
    return torch.cat([q, p, g, c], dim=-1)


def random_graph(n_robots: int, batch: int = 1, seed: int = 0, edge_probability: float = 0.35,
                 isolated: tuple[int, ...] = ()) -> torch.Tensor:
    """Symmetric bool adjacency (batch, n, n) with self loops; robots in ``isolated`` have no neighbours."""
    generator = torch.Generator().manual_seed(seed + 1000)
    upper = torch.rand(batch, n_robots, n_robots, generator=generator) < edge_probability
    upper = torch.triu(upper, diagonal=1)
    adjacency = upper | upper.transpose(-1, -2)
    for robot in isolated:
        adjacency[:, robot, :] = False
        adjacency[:, :, robot] = False
    return adjacency | torch.eye(n_robots, dtype=torch.bool)


@pytest.fixture
def router():
    """A Zenoh session in router mode on a free loopback port: (endpoint, session)."""
    from bus.session import free_tcp_endpoint, open_session, router_config

    endpoint = free_tcp_endpoint()
    with open_session(router_config(endpoint)) as session:
        yield endpoint, session


@pytest.fixture
def actor(float64) -> SquashedGaussianActor:
    return random_actor()


@pytest.fixture
def runtime(actor, tmp_path) -> PolicyRuntime:
    save_checkpoint(tmp_path / "checkpoint", actor)
    return PolicyRuntime.load(tmp_path / "checkpoint" / "weights.npz")


def to_numpy(tensor: torch.Tensor) -> np.ndarray:
    return tensor.detach().cpu().numpy()


PATIENT_DEADLINES = "round_deadline_s = 30.0\n[world]\ncommand_deadline_s = 30.0\n"
"""An experiment's wall-clock deadlines, long enough that a stalled process or a flood's load can only slow a lockstep
co-simulation, never change what it computes (a round message past its deadline is ``missing``, with no decision; a
command past it, a deadline miss): for tests of what a run computes, not of how fast. tests/test_cosim.py holds the
default deadlines under load."""


def patient_experiment(folder: Path, name: str = "patient") -> Path:
    """An experiment file of PATIENT_DEADLINES in ``folder`` (made if missing)."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.toml"
    path.write_text(PATIENT_DEADLINES)
    return path

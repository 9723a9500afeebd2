"""``architecture.kinetic_energy = "physical"``: the momenta enter H only as each robot's own |p^i|^2 / 2m, one answer
in the written reverse pass, autograd and the numpy runtime, and a damping that no neighbour adds to."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from configuration import ConfigError, from_mapping
from controllers.architecture import PolicyArchitecture
from controllers.checkpoint import save_checkpoint
from controllers.neighbourhood import adjacency_from_positions
from controllers.numpy_runtime import PolicyRuntime
from controllers.three_rounds import team_rounds
from tests.conftest import random_actor, random_states, to_numpy
from tests.test_pair_energy import trained_like, written_and_autograd

PHYSICAL = {"interconnection": "own", "potential": "goal_gated", "pair_energy": (8, 8), "pair_energy_gate": "goal",
            "goal_gate_length": 0.1, "kinetic_energy": "physical"}


def team_on_goals(n_robots: int, spacing_m: float, momenta: torch.Tensor) -> torch.Tensor:
    """(1, n, 6): robots in a row ``spacing_m`` apart, each on its goal, with ``momenta`` (n, 2)."""
    states = torch.zeros(1, n_robots, 6, dtype=torch.float64)
    states[0, :, 0] = states[0, :, 4] = spacing_m * torch.arange(n_robots, dtype=torch.float64)
    states[0, :, 2:4] = momenta
    return states


def test_the_written_reverse_pass_of_a_physical_kinetic_energy_agrees_with_autograd(float64, monkeypatch):
    _, _, written, reference = written_and_autograd(trained_like(random_actor(seed=3, **PHYSICAL)), monkeypatch)
    torch.testing.assert_close(written.dH_dx, reference.dH_dx, rtol=0, atol=1e-10)
    torch.testing.assert_close(written.hamiltonians, reference.hamiltonians, rtol=0, atol=1e-12)


@pytest.mark.parametrize("n_robots,seed", [(5, 0), (12, 1)])
def test_a_physical_kinetic_energy_agrees_across_implementations(tmp_path, n_robots, seed):
    actor = trained_like(random_actor(seed=seed, interaction_graph="thinned", **PHYSICAL), seed=seed)
    save_checkpoint(tmp_path / "physical", actor)
    runtime = PolicyRuntime.load(tmp_path / "physical" / "weights.npz")
    states = random_states(n_robots, seed=20 * n_robots + seed, half_width_m=0.6)
    adjacency = adjacency_from_positions(states[..., :2], 0.75)
    batched = actor(states, adjacency, deterministic=True).policy
    rounds = team_rounds(runtime, to_numpy(states[0]), to_numpy(adjacency[0]), r_comm_m=0.75)
    np.testing.assert_allclose(rounds.mean, to_numpy(batched.mean[0]), rtol=0, atol=1e-5)
    np.testing.assert_allclose(rounds.dH_dx, to_numpy(batched.dH_dx[0]), rtol=0, atol=1e-5)


@pytest.mark.parametrize("n_robots", [1, 3, 6])
def test_on_their_goals_each_robots_dH_dp_is_its_velocity_whatever_its_neighbourhood(float64, n_robots):
    """dH/dp^i = p^i / m on the goals (its positions' errors zero) for one robot alone and in a row of six 0.3 m
    apart; the paper's learned kinetic energy, on the same states, puts a p-stiffness there that grows with the
    number of neighbours that hold robot i."""
    momenta = 0.02 * torch.ones(n_robots, 2, dtype=torch.float64)
    states = team_on_goals(n_robots, 0.3, momenta)
    adjacency = adjacency_from_positions(states[..., :2], 0.75)
    physical = trained_like(random_actor(seed=1, **PHYSICAL)).mean(states, adjacency)
    mass = PolicyArchitecture(**PHYSICAL).mass_kg
    torch.testing.assert_close(physical.dH_dx[0, :, 2:], momenta / mass, rtol=0, atol=1e-12)


def test_the_learned_kinetic_energys_p_stiffness_grows_with_the_neighbours_that_hold_a_robot(float64):
    """The contrast of the test above: with kinetic_energy "learned", the middle robot of a row on its goals has a
    larger dH/dp for the same velocity when more neighbours hold it in their H^j."""
    learned = trained_like(random_actor(seed=1, **{**PHYSICAL, "kinetic_energy": "learned"}))

    def stiffness(n_robots: int) -> float:
        states = team_on_goals(n_robots, 0.3, 0.02 * torch.ones(n_robots, 2, dtype=torch.float64))
        adjacency = adjacency_from_positions(states[..., :2], 0.75)
        middle = n_robots // 2
        return float(learned.mean(states, adjacency).dH_dx[0, middle, 2:].norm() / (0.02 * 2 ** 0.5))

    assert stiffness(5) > 2.0 * stiffness(1)


def test_a_physical_kinetic_energy_is_refused_for_a_kind_with_its_own_H():
    with pytest.raises(ConfigError, match="kinetic_energy"):
        from_mapping(PolicyArchitecture, {"kind": "classical", "kinetic_energy": "physical"})

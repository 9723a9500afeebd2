"""J_theta is skew-symmetric, R_theta is PSD and H_theta is bounded below, for any input (paper Sec. IV)."""

import pytest
import torch

from controllers.phmarl_policy import SWISH_MINIMUM
from tests.conftest import random_graph, random_states


@pytest.mark.parametrize("seed", range(5))
def test_interconnection_is_skew_symmetric_on_random_inputs(actor, seed):
    states = random_states(7, batch=4, seed=seed)
    j, _ = actor.mean.port_matrices(states, random_graph(7, batch=4, seed=seed, isolated=(3,)))
    assert torch.count_nonzero(j + j.transpose(-1, -2)) == 0, "J + J^T must be exactly zero"
    assert j.abs().max() > 0, "J must not be trivially zero"


@pytest.mark.parametrize("seed", range(5))
def test_dissipation_has_no_eigenvalue_below_minus_1e9(actor, seed):
    states = random_states(7, batch=4, seed=seed) * 5.0
    _, r = actor.mean.port_matrices(states, random_graph(7, batch=4, seed=seed, edge_probability=0.6))
    assert torch.equal(r, r.transpose(-1, -2)), "R must be symmetric"
    smallest = torch.linalg.eigvalsh(r).min().item()
    assert smallest >= -1e-9, f"R has eigenvalue {smallest}"


def test_interconnection_and_dissipation_are_zero_between_non_neighbours(actor):
    adjacency = random_graph(6, seed=3)
    j, r = actor.mean.port_matrices(random_states(6, seed=3), adjacency)
    blocks_j = j[0].reshape(6, 4, 6, 4).abs().sum(dim=(1, 3))
    blocks_r = r[0].reshape(6, 4, 6, 4).abs().sum(dim=(1, 3))
    assert torch.all(blocks_j[~adjacency[0]] == 0) and torch.all(blocks_r[~adjacency[0]] == 0)


@pytest.mark.parametrize("scale", [1.0, 100.0, 1e4])
def test_hamiltonian_is_bounded_below_by_the_swish_minimum(actor, scale):
    states = random_states(9, batch=8, seed=int(scale)) * scale
    adjacency = random_graph(9, batch=8, seed=1, edge_probability=0.5)
    out = actor.mean(states, adjacency)
    bound = SWISH_MINIMUM * actor.architecture.u_outputs * adjacency.sum(dim=-1)
    assert torch.all(out.hamiltonians >= bound - 1e-9), "H^i fell below its structural lower bound"


def test_control_law_matches_the_closed_loop_momentum_dynamics(actor):
    """IDA-PBC matching (Eq. open_loop_intro_controller): -b p / m + u = [(J_theta - R_theta) dH_theta/dx]_p."""
    states = random_states(5, batch=3, seed=7)
    adjacency = random_graph(5, batch=3, seed=7, edge_probability=0.5)
    out = actor.mean(states, adjacency)
    j, r = actor.mean.port_matrices(states, adjacency)
    flow = ((j - r) @ out.dH_dx.reshape(3, 20, 1)).reshape(3, 5, 4)
    model = actor.mean.model
    open_loop_momentum_rate = -model.damping_n_s_per_m * states[..., 2:4] / model.mass_kg + out.mean
    torch.testing.assert_close(open_loop_momentum_rate, flow[..., 2:4], rtol=0, atol=1e-12)

"""The policies are local (exactly), permutation-equivariant, and run any team size with one set of weights."""

import pytest
import torch

from controllers.neighbourhood import adjacency_from_positions
from tests.conftest import random_actor, random_graph, random_states

R_COMM_M = 0.45
LOCAL_KINDS = ("phmarl", "gsa")


def team_with_far_robot(far_position_m: tuple[float, float], seed: int = 0) -> torch.Tensor:
    states = random_states(8, seed=seed, half_width_m=0.6)
    states[0, 5, 0:2] = torch.tensor(far_position_m)
    states[0, 5, 4:6] = torch.tensor(far_position_m) + 0.3
    return states


@pytest.mark.parametrize("kind", LOCAL_KINDS)
def test_moving_out_of_range_robot_leaves_others_actions_unchanged(float64, kind):
    actor = random_actor(kind)
    outputs = []
    for far in ((5.0, 5.0), (-40.0, 12.0)):
        states = team_with_far_robot(far)
        adjacency = adjacency_from_positions(states[..., :2], R_COMM_M)
        assert not adjacency[0, 5, torch.arange(8) != 5].any(), "robot 5 must be out of everyone's range"
        outputs.append(actor(states, adjacency, deterministic=True))
    others = torch.arange(8) != 5
    assert torch.equal(outputs[0].policy.mean[0, others], outputs[1].policy.mean[0, others]), "mean actions changed"
    assert torch.equal(outputs[0].log_std[0, others], outputs[1].log_std[0, others]), "standard deviations changed"
    if kind == "phmarl":
        assert torch.equal(outputs[0].policy.dH_dx[0, others], outputs[1].policy.dH_dx[0, others]), "dH/dx changed"


def test_robot_beyond_three_hops_does_not_affect_an_action(actor):
    """mu^i reads dH/dx^j of neighbours, which read H^k of theirs, which read x of theirs: 3 hops on a path."""
    n = 6
    path = torch.zeros(1, n, n, dtype=torch.bool)
    for a in range(n - 1):
        path[0, a, a + 1] = path[0, a + 1, a] = True
    states = random_states(n, seed=4)
    moved = states.clone()
    moved[0, 4, :4] += torch.tensor([0.7, -0.3, 1.1, 0.2])
    before, after = actor.mean(states, path).mean, actor.mean(moved, path).mean
    assert torch.equal(before[0, 0], after[0, 0]), "robot 0 is 4 hops from robot 4 and must not feel it"
    assert not torch.equal(before[0, 1], after[0, 1]), "robot 1 is 3 hops from robot 4 and should feel it"


@pytest.mark.parametrize("kind", LOCAL_KINDS)
def test_permuting_robots_permutes_actions(float64, kind):
    actor = random_actor(kind, seed=2)
    states = random_states(9, batch=2, seed=5)
    adjacency = random_graph(9, batch=2, seed=5, isolated=(2,))
    permutation = torch.randperm(9, generator=torch.Generator().manual_seed(9))
    out = actor(states, adjacency, deterministic=True)
    permuted = actor(states[:, permutation], adjacency[:, permutation][:, :, permutation], deterministic=True)
    torch.testing.assert_close(permuted.policy.mean, out.policy.mean[:, permutation], rtol=0, atol=1e-12)
    torch.testing.assert_close(permuted.log_std, out.log_std[:, permutation], rtol=0, atol=1e-12)


@pytest.mark.parametrize("n_robots", [1, 2, 5, 16, 32])
def test_one_set_of_weights_runs_teams_of_1_to_32(actor, n_robots):
    states = random_states(n_robots, batch=2, seed=n_robots, half_width_m=1.5)
    out = actor(states, adjacency_from_positions(states[..., :2], R_COMM_M))
    assert out.action.shape == (2, n_robots, 2)
    assert torch.isfinite(out.action).all() and torch.isfinite(out.log_prob).all()
    assert torch.all(out.action.abs() <= actor.architecture.action_scale)


def test_a_single_robot_feels_only_its_own_goal(actor):
    states = random_states(1, seed=3)
    moved_goal = states.clone()
    moved_goal[0, 0, 4:6] += 0.5
    adjacency = torch.ones(1, 1, 1, dtype=torch.bool)
    assert not torch.equal(actor.mean(states, adjacency).mean, actor.mean(moved_goal, adjacency).mean)


def test_asymmetric_adjacency_is_rejected(actor):
    adjacency = torch.eye(3, dtype=torch.bool).unsqueeze(0).clone()
    adjacency[0, 0, 1] = True
    with pytest.raises(ValueError, match="symmetric"):
        actor.mean(random_states(3), adjacency)


def test_an_isolated_robot_acts_as_a_team_of_one(actor):
    states = random_states(6, seed=12)
    team = actor.mean(states, random_graph(6, seed=12, isolated=(4,)))
    alone = actor.mean(states[:, 4:5], torch.ones(1, 1, 1, dtype=torch.bool))
    torch.testing.assert_close(team.mean[:, 4], alone.mean[:, 0], rtol=0, atol=1e-12)
    torch.testing.assert_close(team.dH_dx[:, 4], alone.dH_dx[:, 0], rtol=0, atol=1e-12)

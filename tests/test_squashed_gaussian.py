"""The actor is the squashed Gaussian of paper Eq. squashed_normal, for every architecture."""

import math

import pytest
import torch
from torch.distributions import Normal, TransformedDistribution
from torch.distributions.transforms import AffineTransform, TanhTransform

from tests.conftest import random_actor, random_graph, random_states

KINDS = [("phmarl", {}), ("gsa", {}), ("mlp", {"n_robots": 4}), ("msa", {"n_robots": 4})]


@pytest.mark.parametrize("kind,extra", KINDS)
def test_log_prob_equals_the_change_of_variables_density(float64, kind, extra):
    actor = random_actor(kind, action_scale=2.0, **extra)
    states, adjacency = random_states(4, batch=3, seed=1), random_graph(4, batch=3, seed=1)
    out = actor(states, adjacency, generator=torch.Generator().manual_seed(0))
    reference = TransformedDistribution(Normal(out.policy.mean, out.log_std.exp()), [TanhTransform(), AffineTransform(0.0, 2.0)])
    expected = reference.log_prob(out.action).sum(dim=(-1, -2))
    torch.testing.assert_close(out.log_prob, expected, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("kind,extra", KINDS)
def test_actions_stay_within_the_scale_and_log_std_within_its_bounds(float64, kind, extra):
    actor = random_actor(kind, action_scale=0.5, **extra)
    states = random_states(4, batch=64, seed=2) * 20.0
    out = actor(states, random_graph(4, batch=64, seed=2))
    assert torch.all(out.action.abs() <= 0.5)
    assert torch.all(out.log_std >= -5.0) and torch.all(out.log_std <= 2.0)


def test_deterministic_action_is_the_squashed_mean(actor):
    states, adjacency = random_states(5, seed=3), random_graph(5, seed=3)
    out = actor(states, adjacency, deterministic=True)
    assert torch.equal(out.action, torch.tanh(out.policy.mean) * actor.architecture.action_scale)


def test_gradients_reach_every_parameter_through_the_actor_loss(float64):
    actor = random_actor("phmarl")
    out = actor(random_states(4, batch=8, seed=4), random_graph(4, batch=8, seed=4, edge_probability=0.7), create_graph=True)
    (out.action.square().sum() + out.log_prob.sum()).backward()
    without = [name for name, p in actor.named_parameters() if p.grad is None or p.grad.abs().max() == 0]
    assert not without, f"no gradient reaches {without}"


@pytest.mark.parametrize("kind", ["mlp", "msa"])
def test_fixed_size_ablation_rejects_another_team_size(float64, kind):
    actor = random_actor(kind, n_robots=4)
    with pytest.raises(ValueError, match="built for 4 robots; got a team of 5"):
        actor(random_states(5), random_graph(5))


@pytest.mark.parametrize("kind", ["mlp", "msa"])
def test_fixed_size_ablation_is_not_local(float64, kind):
    """The ablations see the whole team: a far robot changes the others' actions (the contrast to pH-MARL)."""
    actor = random_actor(kind, n_robots=4)
    states = random_states(4, seed=5)
    moved = states.clone()
    moved[0, 3, :2] += 10.0
    isolated = random_graph(4, isolated=(3,))
    assert not torch.equal(actor.mean(states, isolated).mean[0, :3], actor.mean(moved, isolated).mean[0, :3])


def test_gaussian_term_matches_closed_form_at_the_mean(actor):
    states, adjacency = random_states(3, seed=6), random_graph(3, seed=6)
    out = actor(states, adjacency, deterministic=True)
    jacobian = torch.log(actor.architecture.action_scale * (1 - torch.tanh(out.policy.mean) ** 2))
    expected = (-out.log_std - 0.5 * math.log(2 * math.pi) - jacobian).sum(dim=(-1, -2))
    torch.testing.assert_close(out.log_prob, expected)

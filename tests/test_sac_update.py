"""The soft actor-critic update: its target, its temperature and its target networks."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from controllers.actor import SquashedGaussianActor
from controllers.architecture import PolicyArchitecture
from training.replay_buffer import ReplayBuffer, Transitions
from training.sac import SoftActorCritic
from training.training_config import SACConfig

N_ROBOTS = 3


def transitions(count: int, seed: int = 0, terminated: bool = False, truncated: bool = False) -> Transitions:
    generator = torch.Generator().manual_seed(seed)
    states = torch.randn(count, N_ROBOTS, 6, generator=generator)
    following = torch.randn(count, N_ROBOTS, 6, generator=generator)
    full = torch.ones(count, N_ROBOTS, N_ROBOTS, dtype=torch.bool)
    return Transitions(states=states, adjacency=full, actions=torch.rand(count, N_ROBOTS, 2, generator=generator) * 2 - 1,
                       rewards=torch.randn(count, N_ROBOTS, generator=generator), next_states=following, next_adjacency=full,
                       terminated=torch.full((count,), terminated), truncated=torch.full((count,), truncated))


def make_sac(**config) -> SoftActorCritic:
    torch.manual_seed(0)
    actor = SquashedGaussianActor(PolicyArchitecture())
    return SoftActorCritic(actor, N_ROBOTS, SACConfig(critic_hidden=(32, 32), **config))


def test_truncated_transitions_bootstrap_like_continuing_ones():
    sac = make_sac()
    torch.manual_seed(1)
    continuing = sac.critic_target(transitions(8), alpha=1.0)
    torch.manual_seed(1)
    truncated = sac.critic_target(transitions(8, truncated=True), alpha=1.0)
    assert torch.equal(continuing, truncated)


def test_terminal_transitions_target_only_the_team_reward():
    sac = make_sac()
    batch = transitions(8, terminated=True)
    assert torch.allclose(sac.critic_target(batch, alpha=1.0), batch.rewards.sum(dim=-1))


def test_temperature_leaves_the_lower_bound_when_entropy_is_below_target():
    sac = make_sac(alpha_initial=0.1, alpha_lr=1e-2, target_entropy_per_action=50.0)
    for _ in range(3):
        stats = sac.update(transitions(16))
    assert stats.alpha > 0.1 * 1.01


def test_temperature_leaves_the_upper_bound_when_entropy_is_above_target():
    sac = make_sac(alpha_initial=10.0, alpha_lr=1e-2, target_entropy_per_action=-50.0)
    for _ in range(3):
        stats = sac.update(transitions(16))
    assert stats.alpha < 10.0 / 1.01


def test_temperature_stays_within_its_bounds():
    sac = make_sac(alpha_initial=0.1, alpha_lr=0.5, target_entropy_per_action=-50.0)
    for _ in range(5):
        stats = sac.update(transitions(16))
    assert stats.alpha == pytest.approx(0.1, rel=1e-6)


def test_target_critic_moves_by_rho_towards_the_critic():
    sac = make_sac(rho=0.25)
    before = [p.detach().clone() for p in sac.target_critic.parameters()]
    sac.update(transitions(16))
    for old, target, online in zip(before, sac.target_critic.parameters(), sac.critic.parameters()):
        assert torch.allclose(target, 0.75 * old + 0.25 * online.detach(), atol=1e-7)


def test_update_changes_actor_and_critic_and_reports_finite_losses():
    sac = make_sac()
    actor_before = [p.detach().clone() for p in sac.actor.parameters()]
    critic_before = [p.detach().clone() for p in sac.critic.parameters()]
    stats = sac.update(transitions(16))
    assert all(math.isfinite(v) for v in dataclasses.astuple(stats))
    assert any(not torch.equal(a, b) for a, b in zip(actor_before, sac.actor.parameters()))
    assert any(not torch.equal(a, b) for a, b in zip(critic_before, sac.critic.parameters()))


def test_replay_buffer_wraps_around_and_keeps_the_newest():
    buffer = ReplayBuffer(capacity=10, n_robots=N_ROBOTS, state_dim=6)
    buffer.add(transitions(7, seed=1))
    newest = transitions(6, seed=2)
    buffer.add(newest)
    assert buffer.size == 10 and buffer.cursor == 3
    assert torch.equal(buffer.storage.states[7:10], newest.states[:3])
    assert torch.equal(buffer.storage.states[0:3], newest.states[3:])


def test_replay_buffer_state_round_trips():
    buffer = ReplayBuffer(capacity=10, n_robots=N_ROBOTS, state_dim=6)
    buffer.add(transitions(4, seed=3, truncated=True))
    restored = ReplayBuffer(capacity=10, n_robots=N_ROBOTS, state_dim=6)
    restored.load_state_dict(buffer.state_dict())
    assert restored.size == 4
    for name in ("states", "adjacency", "actions", "rewards", "truncated"):
        assert torch.equal(getattr(restored.storage, name)[:4], getattr(buffer.storage, name)[:4])


def test_critic_warmup_updates_leave_the_actor_untouched():
    sac = make_sac(critic_warmup_updates=2)
    actor_before = [p.detach().clone() for p in sac.actor.parameters()]
    critic_before = [p.detach().clone() for p in sac.critic.parameters()]
    sac.update(transitions(16))
    sac.update(transitions(16, seed=1))
    assert all(torch.equal(a, b) for a, b in zip(actor_before, sac.actor.parameters()))
    assert any(not torch.equal(a, b) for a, b in zip(critic_before, sac.critic.parameters()))
    sac.update(transitions(16, seed=2))
    assert any(not torch.equal(a, b) for a, b in zip(actor_before, sac.actor.parameters()))


def test_critic_warmup_updates_hold_the_temperature_with_the_actor():
    sac = make_sac(critic_warmup_updates=2, alpha_lr=0.1)
    alpha_before = sac.alpha
    sac.update(transitions(16))
    sac.update(transitions(16, seed=1))
    assert sac.alpha == alpha_before
    sac.update(transitions(16, seed=2))
    assert sac.alpha != alpha_before


def test_the_actor_learns_at_actor_lr_and_the_critics_at_lr():
    sac = make_sac(lr=3e-4, actor_lr=1e-5)
    assert [group["lr"] for group in sac.actor_optimizer.param_groups] == [1e-5]
    assert [group["lr"] for group in sac.critic_optimizer.param_groups] == [3e-4]
    assert [group["lr"] for group in make_sac(lr=3e-4).actor_optimizer.param_groups] == [3e-4]


def three_robot_scene() -> tuple[torch.Tensor, torch.Tensor]:
    """Robot 0 at the origin pushing away from robot 1 at (0.3, 0), which moves away at 0.1 m/s; robot 2 at (0, 0.4)."""
    states = torch.zeros(1, 3, 6)
    states[0, 1, 0], states[0, 2, 1], states[0, 1, 2] = 0.3, 0.4, 0.1
    actions = torch.zeros(1, 3, 2)
    actions[0, 0, 0] = -1.0
    return states, actions


def test_pair_features_are_each_pairs_distance_closing_speed_and_push_apart():
    from training.critic import pair_features

    states, actions = three_robot_scene()
    # pairs (0, 1), (0, 2), (1, 2): distances, then closing speeds, then pushes apart
    expected = [0.3, 0.4, 0.5, -0.1, 0.0, -0.06, 1.0, 0.0, 0.0]
    assert pair_features(states, actions)[0].tolist() == pytest.approx(expected, abs=1e-6)


def test_a_critic_with_pair_features_reads_three_more_inputs_per_pair_and_trains():
    plain, paired = make_sac(), make_sac(critic_pair_features=True)
    pairs = N_ROBOTS * (N_ROBOTS - 1) // 2
    assert paired.critic.weights[0].shape[1] == plain.critic.weights[0].shape[1] + 3 * pairs
    batch = transitions(32)
    before = paired.critic(batch.states, batch.actions).detach()
    paired.update(batch)
    assert not torch.allclose(paired.critic(batch.states, batch.actions), before)


def test_ordered_pair_features_give_each_robot_every_other_robot_as_it_sees_it():
    from training.critic import ordered_pair_features

    states, actions = three_robot_scene()
    features = ordered_pair_features(states, actions)
    assert features.shape == (1, 3, 2, 9)
    # robot 0 sees robot 1: offset, relative velocity, robot 1's action, distance, closing speed, push apart
    assert features[0, 0, 0].tolist() == pytest.approx([0.3, 0.0, 0.1, 0.0, 0.0, 0.0, 0.3, -0.1, 1.0], abs=1e-6)
    # robot 1 sees robot 0 (its first other): the same pair from the other side
    assert features[0, 1, 0].tolist() == pytest.approx([-0.3, 0.0, -0.1, 0.0, -1.0, 0.0, 0.3, -0.1, 1.0], abs=1e-6)


def test_the_set_critic_does_not_depend_on_the_order_of_the_robots():
    sac = make_sac(critic="set")
    batch = transitions(8)
    order = torch.tensor([2, 0, 1])
    assert torch.allclose(sac.critic(batch.states[:, order], batch.actions[:, order]),
                          sac.critic(batch.states, batch.actions), atol=1e-5)


def test_a_set_critic_trained_at_one_team_size_starts_a_stage_at_another():
    three = make_sac(critic="set")
    three.update(transitions(32))
    torch.manual_seed(1)
    five = SoftActorCritic(SquashedGaussianActor(PolicyArchitecture()), 5, SACConfig(critic_hidden=(32, 32), critic="set"))
    five.load_state_dict(three.state_dict())
    states, actions = torch.randn(4, 5, 6), torch.rand(4, 5, 2) * 2 - 1
    assert torch.equal(five.critic(states, actions), three.critic(states, actions))


def test_a_set_critic_trains():
    sac = make_sac(critic="set")
    batch = transitions(32)
    before = sac.critic(batch.states, batch.actions).detach()
    sac.update(batch)
    assert not torch.allclose(sac.critic(batch.states, batch.actions), before)


def test_pair_features_are_refused_for_the_set_critic_which_has_its_own():
    from configuration import ConfigError

    with pytest.raises(ConfigError, match="sac.critic_pair_features"):
        SACConfig(critic="set", critic_pair_features=True).validate()

"""Messages impaired while training: the batched policy with disturbed messages computes what the numpy rounds compute
from the same disturbed messages, and the draws do what the deployed layer's loss and disturbance do."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from bus.impairment.profile_files import load_profile
from configuration import ConfigError, from_mapping
from configuration.toml_files import read_toml
from controllers.checkpoint import save_checkpoint
from controllers.message_noise import ROUND2_DIM, MessageNoise
from controllers.neighbourhood import adjacency_from_positions, neighbourhoods
from controllers.numpy_runtime import PolicyRuntime, Round2Message
from controllers.three_rounds import team_rounds
from tests.conftest import random_actor, random_states, to_numpy
from tests.test_pair_energy import trained_like
from training.message_impairment import links_lost, message_noise
from training.sac import SoftActorCritic
from training.training_config import ImpairmentConfig, SACConfig, TrainConfig

ROOT = Path(__file__).resolve().parents[1]
DISK_GRAPH_POLICY = {"interconnection": "coupled", "potential": "goal_gated", "pair_energy": (8, 8),
                     "pair_energy_gate": "goal", "goal_gate_length": 0.1, "kinetic_energy": "physical"}


def disturbed_at_random(hoods, state_dim: int, seed: int) -> MessageNoise:
    """Noise on about half the received messages of every round, zero in slot 0 and padding."""
    generator = torch.Generator().manual_seed(seed)
    others = hoods.others

    def draw(width: int) -> torch.Tensor:
        hit = (torch.rand(others.shape, generator=generator) < 0.5) & others
        return 0.3 * torch.randn((*others.shape, width), generator=generator, dtype=torch.float64) * hit.unsqueeze(-1)

    return MessageNoise(state=draw(state_dim), round2=draw(ROUND2_DIM), round3=draw(4))


def deliver_with(noise: MessageNoise, hoods):
    """team_rounds' deliver hook that adds to each message the noise the batched policy gets in its slot."""
    index = to_numpy(hoods.index[0])
    slots = {(int(index[i, k]), i): k for i in range(index.shape[0]) for k in range(1, index.shape[1])
             if bool(hoods.valid[0, i, k])}
    state, round2, round3 = (to_numpy(part[0]) for part in (noise.state, noise.round2, noise.round3))

    def deliver(round_index: int, sender: int, receiver: int, payload):
        k = slots[(sender, receiver)]
        if round_index == 1:
            return payload + state[receiver, k]
        if round_index == 2:
            extra = round2[receiver, k]
            return Round2Message(dH_dx=payload.dH_dx + extra[:4], z_r=payload.z_r + extra[4:8],
                                 z_j=payload.z_j + extra[8:].reshape(4, 4))
        return payload + round3[receiver, k]

    return deliver


@pytest.mark.parametrize("n_robots,seed", [(5, 0), (9, 1)])
def test_a_disturbed_batch_computes_what_the_numpy_rounds_compute_from_the_same_messages(tmp_path, n_robots, seed):
    actor = trained_like(random_actor(seed=seed, **DISK_GRAPH_POLICY), seed=seed)
    save_checkpoint(tmp_path / "policy", actor)
    runtime = PolicyRuntime.load(tmp_path / "policy" / "weights.npz")
    states = random_states(n_robots, seed=30 + seed, half_width_m=0.6)
    adjacency = adjacency_from_positions(states[..., :2], 0.75)
    batch = actor.prepare(states, adjacency)
    batch.message_noise = disturbed_at_random(batch.hoods, states.shape[-1], seed)
    disturbed = actor.act(batch, None).policy
    clean = actor.act(actor.prepare(states, adjacency), None).policy
    rounds = team_rounds(runtime, to_numpy(states[0]), to_numpy(adjacency[0]), deliver=deliver_with(batch.message_noise, batch.hoods))
    np.testing.assert_allclose(rounds.mean, to_numpy(disturbed.mean[0]), rtol=0, atol=1e-6)
    np.testing.assert_allclose(rounds.dH_dx, to_numpy(disturbed.dH_dx[0]), rtol=0, atol=1e-6)
    assert float((disturbed.mean - clean.mean).abs().max()) > 1e-3  # the noise reached the action


def test_a_lost_link_is_lost_both_ways_at_the_profiles_rate():
    torch.manual_seed(0)
    full = torch.ones(4000, 6, 6, dtype=torch.bool)
    kept = links_lost(full, 0.1)
    assert torch.equal(kept, kept.transpose(-1, -2))
    assert bool(kept.diagonal(dim1=-2, dim2=-1).all())
    pairs = 4000 * 15
    lost = int((~kept).triu(diagonal=1).sum())
    assert abs(lost / pairs - 0.1) < 4 * math.sqrt(0.1 * 0.9 / pairs)


def test_a_disturbed_message_is_one_draw_over_its_whole_payload_at_the_profiles_rate_and_variance():
    torch.manual_seed(1)
    hoods = neighbourhoods(torch.ones(3000, 5, 5, dtype=torch.bool))
    config = ImpairmentConfig(disturbance_probability=0.1, disturbance_variance=0.05)
    noise = message_noise(hoods, 6, config, policy_units=lambda noise: noise, dtype=torch.float64)
    for part in (noise.state, noise.round2, noise.round3):
        touched = part != 0
        assert not bool(touched[:, :, 0].any())  # a robot's own slot is never sent
        whole = touched.all(dim=-1)
        assert torch.equal(whole, touched.any(dim=-1))  # every float of a disturbed payload, or none
        messages = 3000 * 5 * 4
        assert abs(int(whole.sum()) / messages - 0.1) < 4 * math.sqrt(0.1 * 0.9 / messages)
        assert abs(float(part[touched].std()) - math.sqrt(0.05)) < 0.01


def test_a_round_left_out_of_the_disturbance_is_never_disturbed():
    hoods = neighbourhoods(torch.ones(50, 4, 4, dtype=torch.bool))
    config = ImpairmentConfig(disturbance_probability=1.0, disturbance_rounds=(2,))
    noise = message_noise(hoods, 6, config, policy_units=lambda noise: noise, dtype=torch.float64)
    assert not bool(noise.state.any()) and not bool(noise.round3.any())
    assert bool((noise.round2[:, :, 1:] != 0).all())


def test_with_every_link_lost_a_team_acts_as_robots_that_hear_nobody(float64):
    actor = trained_like(random_actor(seed=2, **DISK_GRAPH_POLICY), seed=2)
    states = random_states(6, batch=3, seed=5, half_width_m=0.4)
    adjacency = adjacency_from_positions(states[..., :2], 0.75)
    assert bool((adjacency.sum(dim=-1) > 1).any())
    sac = SoftActorCritic(actor, 6, SACConfig(), impairment=ImpairmentConfig(link_loss_probability=1.0))
    alone = torch.eye(6, dtype=torch.bool).expand(3, 6, 6)
    torch.manual_seed(7)
    lost = sac.sample(states, adjacency)
    torch.manual_seed(7)
    unheard = sac.actor.act(actor.prepare(states, alone), torch.randn(3, 6, 2))
    torch.testing.assert_close(lost.policy.mean, unheard.policy.mean, rtol=0, atol=1e-12)


def test_impaired_messages_are_refused_for_a_kind_without_messages():
    with pytest.raises(ConfigError, match="impairment"):
        from_mapping(TrainConfig, {"architecture": {"kind": "gsa"}, "impairment": {"link_loss_probability": 0.1}})


def test_a_disturbance_round_named_twice_is_refused():
    with pytest.raises(ConfigError, match="impairment.disturbance_rounds"):
        from_mapping(TrainConfig, {"impairment": {"disturbance_rounds": [1, 1]}})


def test_the_paper_impaired_recipe_trains_under_the_paper_profiles_loss_and_disturbance():
    profile = dict(load_profile("paper").models)
    recipe = read_toml(ROOT / "experiments/train/attempts/robotarium_learned_avoidance_impaired_paper.toml")["impairment"]
    loss, disturbance = profile["bernoulli_loss"], profile["gaussian_disturbance"]
    assert (loss.scope, loss.undirected) == ("link_step", True)  # what links_lost draws
    assert recipe["link_loss_probability"] == loss.probability
    assert recipe["disturbance_probability"] == disturbance.probability
    assert recipe["disturbance_variance"] == disturbance.variance
    assert tuple(recipe.get("disturbance_rounds", (1, 2, 3))) == disturbance.rounds

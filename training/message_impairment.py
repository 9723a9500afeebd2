"""Messages impaired while training: the deployed impairment layer's link loss and disturbance, drawn in torch for a
batch of teams (``[impairment]`` of the training config, training/training_config.ImpairmentConfig).

- **Link loss** (bernoulli_loss, scope "link_step", undirected): one draw per pair {i, j} and policy step; a lost pair
  leaves each other's neighbourhood for all three rounds, so it is an edge removed from the interaction graph before
  the neighbourhoods are laid out (and before thinning, which then decides on the links that remain).
- **Disturbance** (gaussian_disturbance): one draw per message, that is per receiver, sender and round; a disturbed
  message gets zero-mean noise of variance v on every float of its payload (round 1: the sender's state, its q, p and
  g in the networks' length unit; round 2: dH^j/dx^i, Z^R_ji, Z^J_ji; round 3: dH/dx^j). The policy then computes
  what each robot would from what reached it (controllers/message_noise.py).

Two differences from deployment, both stated: the thinned graph is decided on the true positions (a robot deployed
decides it on the positions it received), and the profile's delay is not drawn (every message is this step's).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch

from controllers.dynamics import PHYSICAL_DIM
from controllers.message_noise import ROUND2_DIM, MessageNoise
from controllers.neighbourhood import Neighbourhoods
from training.training_config import ImpairmentConfig


def links_lost(adjacency: torch.Tensor, probability: float) -> torch.Tensor:
    """A symmetric bool adjacency (B, n, n) less the pairs that lost their link this step (each with ``probability``,
    one draw per pair); self loops stay."""
    draws = torch.rand(adjacency.shape, device=adjacency.device) < probability
    lost = torch.triu(draws, diagonal=1)
    return adjacency & ~(lost | lost.transpose(-1, -2))


def message_noise(hoods: Neighbourhoods, state_dim: int, config: ImpairmentConfig,
                  policy_units: Callable[[torch.Tensor], torch.Tensor], dtype: torch.dtype) -> MessageNoise:
    """Noise on every message received in ``hoods``' slots: with ``config.disturbance_probability`` per message, N(0,
    v I) on its floats; zeros in slot 0 (a robot's own) and padding. Round 1's noise, drawn in the state's units, is
    carried into the networks' by ``policy_units`` (controllers/actor.SquashedGaussianActor.policy_units, linear)."""
    others = hoods.others
    std = math.sqrt(config.disturbance_variance)

    def disturbed(round_index: int, width: int) -> torch.Tensor:
        shape = (*others.shape, width)
        if round_index not in config.disturbance_rounds or config.disturbance_probability == 0.0:
            return torch.zeros(shape, dtype=dtype, device=others.device)
        hit = (torch.rand(others.shape, device=others.device) < config.disturbance_probability) & others
        return std * torch.randn(shape, dtype=dtype, device=others.device) * hit.unsqueeze(-1).to(dtype)

    return MessageNoise(state=policy_units(disturbed(1, state_dim)), round2=disturbed(2, ROUND2_DIM),
                        round3=disturbed(3, PHYSICAL_DIM))

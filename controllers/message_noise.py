"""What a disturbing network added to the messages each robot received, for the batched torch pH-MARL policy.

The three rounds of :mod:`controllers.three_rounds`, seen from the receiver: robot i, slot k of its neighbourhood
(the sender is j = hoods.index[b, i, k], controllers/neighbourhood.py). Slot 0 (i itself) and padding hold zeros:
nothing is sent there. With this, the policy trained in one batched pass computes what every robot would compute
from what reached it (tests/test_message_noise.py holds it equal to the numpy rounds with the same messages
disturbed), so that a disturbance of the deployed impairment layer can be trained under (training/message_impairment.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from controllers.dynamics import PHYSICAL_DIM

ROUND2_DIM = PHYSICAL_DIM + PHYSICAL_DIM + PHYSICAL_DIM * PHYSICAL_DIM
"""Floats of a round-2 message: dH^j/dx^i (4), Z^R_ji (4), Z^J_ji (4 x 4, row-major)."""


@dataclass
class MessageNoise:
    """Additive noise on every received message, in the units the message carries (round 1: the state as the
    networks see it, policy units; rounds 2 and 3: the port terms, policy units)."""

    state: torch.Tensor
    """(B, n, K, d): added to x^j as robot i received it in round 1."""
    round2: torch.Tensor
    """(B, n, K, 24): added to {dH^j/dx^i, Z^R_ji, Z^J_ji} as robot i received them in round 2."""
    round3: torch.Tensor
    """(B, n, K, 4): added to dH/dx^j as robot i received it in round 3."""

    @property
    def dH_dx(self) -> torch.Tensor:
        """Round 2's dH^j/dx^i part, (B, n, K, 4)."""
        return self.round2[..., :PHYSICAL_DIM]

    @property
    def z_r(self) -> torch.Tensor:
        """Round 2's Z^R_ji part, (B, n, K, 4)."""
        return self.round2[..., PHYSICAL_DIM:2 * PHYSICAL_DIM]

    @property
    def z_j(self) -> torch.Tensor:
        """Round 2's Z^J_ji part, (B, n, K, 4, 4)."""
        return self.round2[..., 2 * PHYSICAL_DIM:].unflatten(-1, (PHYSICAL_DIM, PHYSICAL_DIM))

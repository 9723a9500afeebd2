"""The standard-deviation network of the squashed Gaussian (paper Sec. V-A) for the local policies.

Same trunk as R (Appendix A) with h_1 = n_x + n_u and d_W = n_u. Robot i's tokens are its
neighbourhood tokens, each extended with mu^i, robot i's own mean action: sigma^i then depends only
on what robot i has after round 3, so the stochastic policy stays as local as the mean. The output
is read at robot i's own token. It is used for pH-MARL and GSA.
"""

from __future__ import annotations

import torch
from torch import nn

from controllers.architecture import ACTION_DIM, PolicyArchitecture
from controllers.attention import AttentionTrunk
from controllers.neighbourhood import Neighbourhoods, checked_adjacency, neighbourhood_tokens, neighbourhoods
from controllers.phmarl_policy import split_state


def own_token(outputs: torch.Tensor) -> torch.Tensor:
    """(B, n, K, d) outputs per slot -> (B, n, d): the output at robot i's own token (slot 0)."""
    return outputs[:, :, 0]


class AttentionStdNetwork(nn.Module):
    """Unsquashed log-sigma outputs (..., n, 2) from the neighbourhood and the robot's mean action."""

    def __init__(self, architecture: PolicyArchitecture):
        super().__init__()
        sizes = architecture.trunk_std
        self.trunk = AttentionTrunk(architecture.token_dim + ACTION_DIM, sizes.r, (*sizes.d_hidden, ACTION_DIM), "identity")

    def forward(self, states: torch.Tensor, adjacency: torch.Tensor, mean: torch.Tensor,
                hoods: Neighbourhoods | None = None) -> torch.Tensor:
        """``hoods``: the neighbourhoods of ``adjacency`` when the caller has them (controllers/actor.py)."""
        if hoods is None:
            hoods = neighbourhoods(checked_adjacency(adjacency, states))
        tokens = neighbourhood_tokens(*split_state(states), hoods)
        own_mean = mean.unsqueeze(-2).expand(*tokens.shape[:-1], ACTION_DIM)
        return own_token(self.trunk(torch.cat([tokens, own_mean], dim=-1), hoods.valid))

"""The GSA ablation (paper Appendix A): the R trunk with d_W = n_u, read at the robot's own token.

A graph self-attention policy without the port-Hamiltonian structure: local (the adjacency is the
attention mask) and any team size. The last layer is linear (identity), since a pre-tanh mean must
take both signs. Its standard deviation is :class:`controllers.std_network.AttentionStdNetwork`.
"""

from __future__ import annotations

import torch
from torch import nn

from controllers.architecture import ACTION_DIM, PolicyArchitecture
from controllers.attention import AttentionTrunk
from controllers.neighbourhood import Neighbourhoods, checked_adjacency, neighbourhood_tokens, neighbourhoods
from controllers.phmarl_policy import PolicyOutput, split_state
from controllers.std_network import own_token


class GSAPolicy(nn.Module):
    def __init__(self, architecture: PolicyArchitecture):
        super().__init__()
        sizes = architecture.trunk_R
        self.trunk = AttentionTrunk(architecture.token_dim, sizes.r, (*sizes.d_hidden, ACTION_DIM), "identity")

    def forward(self, states: torch.Tensor, adjacency: torch.Tensor, create_graph: bool = False,
                hoods: Neighbourhoods | None = None) -> PolicyOutput:
        if hoods is None:
            hoods = neighbourhoods(checked_adjacency(adjacency, states))
        tokens = neighbourhood_tokens(*split_state(states), hoods)
        return PolicyOutput(mean=own_token(self.trunk(tokens, hoods.valid)))

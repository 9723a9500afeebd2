"""The twin centralised critics of SAC (paper Sec. V-D): Q(s, a) of the whole team, with target copies.

Each critic is an MLP on every robot's state and action, flattened (the critic is used only in
training, so it may see everything). Both critics run as one batched module: their weights are
stacked and applied with batched matrix products, one pass for the pair.
"""

from __future__ import annotations

import math

import torch
from torch import nn

N_CRITICS = 2


class TwinCritic(nn.Module):
    def __init__(self, n_robots: int, state_dim: int, action_dim: int, hidden: tuple[int, ...]):
        super().__init__()
        sizes = (n_robots * (state_dim + action_dim), *hidden, 1)
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:]):
            bound = 1.0 / math.sqrt(fan_in)  # torch.nn.Linear's default initialisation, per critic
            self.weights.append(nn.Parameter(torch.empty(N_CRITICS, fan_in, fan_out).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(N_CRITICS, 1, fan_out).uniform_(-bound, bound)))

    def forward(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """states (B, n, d), actions (B, n, 2) -> (2, B): Q_1 and Q_2."""
        features = torch.cat([states.flatten(1), actions.flatten(1)], dim=-1)
        hidden = features.unsqueeze(0).expand(N_CRITICS, -1, -1)
        last = len(self.weights) - 1
        for k, (weight, bias) in enumerate(zip(self.weights, self.biases)):
            hidden = torch.baddbmm(bias, hidden, weight)
            if k < last:
                hidden = torch.relu(hidden)
        return hidden.squeeze(-1)

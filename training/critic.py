"""The twin centralised critics of SAC (paper Sec. V-D): Q(s, a) of the whole team, with target copies.

Each critic is an MLP on every robot's state and action, flattened (the critic is used only in
training, so it may see everything). Both critics run as one batched module: their weights are
stacked and applied with batched matrix products, one pass for the pair.

With ``pair_inputs`` the input also holds, for every pair i < j, what an overlap penalty depends on and an MLP
on raw coordinates finds hard to form (:func:`pair_features`): the distance d_ij = |q^i - q^j| (m), the closing
speed -(p^i - p^j) . u_ij (mass 1 kg: p is the velocity) and the actions' push apart (a^i - a^j) . u_ij, with u_ij = (q^i - q^j) / d_ij. The last
is linear in the actions, so dQ/da^i has a direct path along the line to each other robot: the direction in which a
learned inter-robot term of the policy acts.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from controllers.neighbourhood import P, Q

N_CRITICS = 2
PAIR_FEATURES = 3
"""Per pair of robots: distance, closing speed, push apart."""


def pair_features(states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """states (B, n, d) with q and p in their slots Q and P (mass 1 kg: p is the velocity), actions (B, n, 2) ->
    (B, 3 n (n - 1) / 2): per pair i < j, its distance, closing speed and the actions' push apart."""
    n = states.shape[-2]
    first, second = torch.triu_indices(n, n, 1, device=states.device)
    offset = states[:, first, Q] - states[:, second, Q]
    distance = torch.linalg.vector_norm(offset, dim=-1, keepdim=True)
    direction = offset / distance.clamp_min(1e-6)
    closing = -((states[:, first, P] - states[:, second, P]) * direction).sum(dim=-1)
    push = ((actions[:, first] - actions[:, second]) * direction).sum(dim=-1)
    return torch.cat([distance.squeeze(-1), closing, push], dim=-1)


class TwinCritic(nn.Module):
    def __init__(self, n_robots: int, state_dim: int, action_dim: int, hidden: tuple[int, ...], pair_inputs: bool = False):
        super().__init__()
        self.pair_inputs = pair_inputs
        pairs = n_robots * (n_robots - 1) // 2 if pair_inputs else 0
        sizes = (n_robots * (state_dim + action_dim) + PAIR_FEATURES * pairs, *hidden, 1)
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:]):
            bound = 1.0 / math.sqrt(fan_in)  # torch.nn.Linear's default initialisation, per critic
            self.weights.append(nn.Parameter(torch.empty(N_CRITICS, fan_in, fan_out).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(N_CRITICS, 1, fan_out).uniform_(-bound, bound)))

    def forward(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """states (B, n, d), actions (B, n, 2) -> (2, B): Q_1 and Q_2."""
        parts = [states.flatten(1), actions.flatten(1)]
        if self.pair_inputs:
            parts.append(pair_features(states, actions))
        features = torch.cat(parts, dim=-1)
        hidden = features.unsqueeze(0).expand(N_CRITICS, -1, -1)
        last = len(self.weights) - 1
        for k, (weight, bias) in enumerate(zip(self.weights, self.biases)):
            hidden = torch.baddbmm(bias, hidden, weight)
            if k < last:
                hidden = torch.relu(hidden)
        return hidden.squeeze(-1)

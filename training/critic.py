"""The twin centralised critics of SAC (paper Sec. V-D): Q(s, a) of the whole team, with target copies.

Both critics of a pair run as one batched module (:class:`TwinMLP`): their weights are stacked and applied with
batched matrix products, one pass for the two. The critic is used only in training, so it may see everything.

Two kinds (``sac.critic``):

- ``"flat"`` (:class:`TwinCritic`): an MLP on every robot's state and action, flattened. It is built for one team
  size. With ``pair_inputs`` its input also holds, for every pair i < j, what an overlap penalty depends on and an
  MLP on raw coordinates finds hard to form (:func:`pair_features`): the distance d_ij = |q^i - q^j| (m), the closing
  speed -(p^i - p^j) . u_ij (mass 1 kg: p is the velocity) and the actions' push apart (a^i - a^j) . u_ij, with
  u_ij = (q^i - q^j) / d_ij. The last is linear in the actions, so dQ/da^i has a direct path along the line to each
  other robot: the direction in which a learned inter-robot term of the policy acts.
- ``"set"`` (:class:`SetCritic`): Q = sum_i rho([x^i, g^i - q^i, a^i, sum_{j != i} psi(e^ij)]), with e^ij robot j as
  robot i sees it (:func:`ordered_pair_features`). The team's reward is the sum of the robots' rewards, and each term
  sees the whole team through the sum over j, so nothing is lost by the decomposition. Its weights do not depend on
  the team size: a critic trained at n = 4 starts a stage at n = 8 (``sac.init_training_state``) instead of a fresh
  one, and a run at n = 16 costs pairs, not a wider input layer.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from controllers.neighbourhood import G, P, Q

N_CRITICS = 2
PAIR_FEATURES = 3
"""Per pair of robots: distance, closing speed, push apart."""
ORDERED_PAIR_FEATURES = 2 + 2 + 2 + PAIR_FEATURES
"""Per ordered pair (i, j): q^j - q^i, p^j - p^i, a^j, and the three of :data:`PAIR_FEATURES`."""
SET_PAIR_HIDDEN = (64, 64)
"""Widths of the set critic's pair network psi; its output is the last of them."""


def pair_features(states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """states (B, n, d) with q and p in their slots Q and P (mass 1 kg: p is the velocity), actions (B, n, 2) ->
    (B, 3 n (n - 1) / 2): per pair i < j, its distance, closing speed and the actions' push apart."""
    n = states.shape[-2]
    first, second = torch.triu_indices(n, n, 1, device=states.device)
    distance, closing, push = _line_features(states[:, first], states[:, second], actions[:, first], actions[:, second])
    return torch.cat([distance, closing, push], dim=-1)


def ordered_pair_features(states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """states (B, n, d), actions (B, n, 2) -> (B, n, n - 1, 9): for robot i and each other robot j (in index order),
    [q^j - q^i, p^j - p^i, a^j, d_ij, closing speed, push apart] (the last three as :func:`pair_features`)."""
    n = states.shape[-2]
    eye = torch.eye(n, dtype=torch.bool, device=states.device)
    own, other = torch.nonzero(~eye, as_tuple=True)  # row-major: for each i, every j != i in order
    s_i, s_j, a_i, a_j = states[:, own], states[:, other], actions[:, own], actions[:, other]
    distance, closing, push = _line_features(s_i, s_j, a_i, a_j)
    features = torch.cat([s_j[..., Q] - s_i[..., Q], s_j[..., P] - s_i[..., P], a_j,
                          distance.unsqueeze(-1), closing.unsqueeze(-1), push.unsqueeze(-1)], dim=-1)
    return features.reshape(states.shape[0], n, n - 1, ORDERED_PAIR_FEATURES)


def _line_features(s_i, s_j, a_i, a_j):
    """Distance, closing speed and push apart of robots i and j along u_ij = (q^i - q^j) / d_ij (each (..., ))."""
    offset = s_i[..., Q] - s_j[..., Q]
    distance = torch.linalg.vector_norm(offset, dim=-1, keepdim=True)
    direction = offset / distance.clamp_min(1e-6)
    closing = -((s_i[..., P] - s_j[..., P]) * direction).sum(dim=-1)
    push = ((a_i - a_j) * direction).sum(dim=-1)
    return distance.squeeze(-1), closing, push


class TwinMLP(nn.Module):
    """Two MLPs of the same sizes with stacked weights: (2, M, sizes[0]) or (M, sizes[0]) -> (2, M, sizes[-1])."""

    def __init__(self, sizes: tuple[int, ...], last_relu: bool = False):
        super().__init__()
        self.last_relu = last_relu
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:]):
            bound = 1.0 / math.sqrt(fan_in)  # torch.nn.Linear's default initialisation, per critic
            self.weights.append(nn.Parameter(torch.empty(N_CRITICS, fan_in, fan_out).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(N_CRITICS, 1, fan_out).uniform_(-bound, bound)))

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        hidden = features if features.ndim == 3 else features.unsqueeze(0).expand(N_CRITICS, -1, -1)
        last = len(self.weights) - 1
        for k, (weight, bias) in enumerate(zip(self.weights, self.biases)):
            hidden = torch.baddbmm(bias, hidden, weight)
            if k < last or self.last_relu:
                hidden = torch.relu(hidden)
        return hidden


class TwinCritic(TwinMLP):
    """The flat critic: one MLP on all robots' states and actions (and, with ``pair_inputs``, the pair features)."""

    def __init__(self, n_robots: int, state_dim: int, action_dim: int, hidden: tuple[int, ...], pair_inputs: bool = False):
        pairs = n_robots * (n_robots - 1) // 2 if pair_inputs else 0
        super().__init__((n_robots * (state_dim + action_dim) + PAIR_FEATURES * pairs, *hidden, 1))
        self.pair_inputs = pair_inputs

    def forward(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """states (B, n, d), actions (B, n, 2) -> (2, B): Q_1 and Q_2."""
        parts = [states.flatten(1), actions.flatten(1)]
        if self.pair_inputs:
            parts.append(pair_features(states, actions))
        return super().forward(torch.cat(parts, dim=-1)).squeeze(-1)


class SetCritic(nn.Module):
    """The set critic of the module docstring: a pair network psi summed over the others, then a robot network rho
    summed over the team. Any team size of two or more robots."""

    def __init__(self, state_dim: int, action_dim: int, hidden: tuple[int, ...]):
        super().__init__()
        self.pair = TwinMLP((ORDERED_PAIR_FEATURES, *SET_PAIR_HIDDEN), last_relu=True)
        self.robot = TwinMLP((state_dim + 2 + action_dim + SET_PAIR_HIDDEN[-1], *hidden, 1))

    def forward(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """states (B, n, d), actions (B, n, 2) -> (2, B): Q_1 and Q_2."""
        batch, n = states.shape[:2]
        pairs = ordered_pair_features(states, actions).reshape(batch * n * (n - 1), ORDERED_PAIR_FEATURES)
        heard = self.pair(pairs).reshape(N_CRITICS, batch * n, n - 1, -1).sum(dim=2)
        own = torch.cat([states, states[..., G] - states[..., Q], actions], dim=-1).reshape(batch * n, -1)
        robot_input = torch.cat([own.unsqueeze(0).expand(N_CRITICS, -1, -1), heard], dim=-1)
        return self.robot(robot_input).reshape(N_CRITICS, batch, n).sum(dim=-1)


CRITICS = {
    "flat": lambda n_robots, state_dim, action_dim, hidden, pair_inputs: TwinCritic(n_robots, state_dim, action_dim,
                                                                                     hidden, pair_inputs),
    "set": lambda n_robots, state_dim, action_dim, hidden, pair_inputs: SetCritic(state_dim, action_dim, hidden),
}
"""The critics ``sac.critic`` names, by kind (training.training_config.CRITIC_KINDS lists the same)."""


def make_critic(kind: str, n_robots: int, state_dim: int, action_dim: int, hidden: tuple[int, ...],
                pair_inputs: bool = False) -> nn.Module:
    """The twin critic ``sac.critic`` names: "flat" (:class:`TwinCritic`) or "set" (:class:`SetCritic`)."""
    return CRITICS[kind](n_robots, state_dim, action_dim, hidden, pair_inputs)

"""The MSA ablation (paper Appendix A): perceptron, team self-attention, perceptron; fixed team size.

Mean: a linear layer [n n_x, n n_x]; its output, as n tokens of n_x features, is query, key and
value of one self-attention layer (softmax(X X^T / sqrt n) X); a linear layer [n n_x, n n_u]. The
standard deviation has the same shape with a first layer [n (n_x + n_u), n n_u]. Every robot sees
the whole team: not local.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from controllers.architecture import ACTION_DIM, PolicyArchitecture
from controllers.mlp_policy import check_team_size
from controllers.neighbourhood import robot_features
from controllers.phmarl_policy import PolicyOutput


class TeamSelfAttention(nn.Module):
    """Linear, self-attention with Q = K = V = the linear features, linear."""

    def __init__(self, n_robots: int, in_per_robot: int, token_dim: int, out_per_robot: int):
        super().__init__()
        self.n_robots, self.token_dim = n_robots, token_dim
        self.encode = nn.Linear(n_robots * in_per_robot, n_robots * token_dim)
        self.decode = nn.Linear(n_robots * token_dim, n_robots * out_per_robot)

    def forward(self, per_robot: torch.Tensor) -> torch.Tensor:
        tokens = self.encode(per_robot.flatten(-2)).unflatten(-1, (self.n_robots, self.token_dim))
        weights = torch.softmax(tokens @ tokens.transpose(-1, -2) / math.sqrt(self.n_robots), dim=-1)
        return self.decode((weights @ tokens).flatten(-2)).unflatten(-1, (self.n_robots, -1))


class MSAPolicy(nn.Module):
    def __init__(self, architecture: PolicyArchitecture):
        super().__init__()
        self.n_robots = n = architecture.n_robots
        self.net = TeamSelfAttention(n, architecture.token_dim, architecture.token_dim, ACTION_DIM)

    def forward(self, states: torch.Tensor, adjacency: torch.Tensor, create_graph: bool = False) -> PolicyOutput:
        check_team_size(states, self.n_robots, "MSA")
        return PolicyOutput(mean=self.net(robot_features(states)))


class MSAStdNetwork(nn.Module):
    def __init__(self, architecture: PolicyArchitecture):
        super().__init__()
        self.n_robots = n = architecture.n_robots
        self.net = TeamSelfAttention(n, architecture.token_dim + ACTION_DIM, ACTION_DIM, ACTION_DIM)

    def forward(self, states: torch.Tensor, adjacency: torch.Tensor, mean: torch.Tensor) -> torch.Tensor:
        check_team_size(states, self.n_robots, "MSA")
        return self.net(torch.cat([robot_features(states), mean], dim=-1))

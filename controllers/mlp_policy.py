"""The MLP ablation (paper Appendix A): one perceptron over the whole team, for a fixed team size.

Mean: [n n_x, n n_u, n n_u], swish hidden, linear output. Standard deviation: the same with input
n (n_x + n_u) (the team's features and mean actions). Not local and not scalable by construction:
it sees every robot, and its weights fix n (``PolicyArchitecture.n_robots``).
"""

from __future__ import annotations

import torch
from torch import nn

from controllers.architecture import ACTION_DIM, PolicyArchitecture
from controllers.neighbourhood import robot_features
from controllers.phmarl_policy import PolicyOutput


def check_team_size(states: torch.Tensor, n_robots: int, kind: str) -> None:
    if states.shape[-2] != n_robots:
        raise ValueError(f"the {kind} policy was built for {n_robots} robots; got a team of {states.shape[-2]}")


def team_perceptron(in_features: int, hidden: int, out_features: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(in_features, hidden), nn.SiLU(), nn.Linear(hidden, out_features))


class MLPPolicy(nn.Module):
    def __init__(self, architecture: PolicyArchitecture):
        super().__init__()
        self.n_robots = n = architecture.n_robots
        self.net = team_perceptron(n * architecture.token_dim, n * ACTION_DIM, n * ACTION_DIM)

    def forward(self, states: torch.Tensor, adjacency: torch.Tensor, create_graph: bool = False) -> PolicyOutput:
        check_team_size(states, self.n_robots, "MLP")
        mean = self.net(robot_features(states).flatten(-2))
        return PolicyOutput(mean=mean.unflatten(-1, (self.n_robots, ACTION_DIM)))


class MLPStdNetwork(nn.Module):
    def __init__(self, architecture: PolicyArchitecture):
        super().__init__()
        self.n_robots = n = architecture.n_robots
        self.net = team_perceptron(n * (architecture.token_dim + ACTION_DIM), n * ACTION_DIM, n * ACTION_DIM)

    def forward(self, states: torch.Tensor, adjacency: torch.Tensor, mean: torch.Tensor) -> torch.Tensor:
        check_team_size(states, self.n_robots, "MLP")
        features = torch.cat([robot_features(states), mean], dim=-1).flatten(-2)
        return self.net(features).unflatten(-1, (self.n_robots, ACTION_DIM))

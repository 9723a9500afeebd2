"""Neighbourhoods and attention tokens for the batched torch policies.

The interaction graph is undirected (paper Sec. III): [A]_ij = [A]_ji, and N^i includes i. It comes
from positions and a communication radius, or is given. The token layout and the error state are
defined in :mod:`controllers.architecture`.
"""

from __future__ import annotations

import torch

from controllers.architecture import STATE_BASE_DIM
from controllers.dynamics import PHYSICAL_DIM, POSITION_DIM

Q = slice(0, POSITION_DIM)
P = slice(POSITION_DIM, PHYSICAL_DIM)
G = slice(PHYSICAL_DIM, STATE_BASE_DIM)


def adjacency_from_positions(positions_m: torch.Tensor, r_comm_m: float) -> torch.Tensor:
    """(..., n, 2) positions -> (..., n, n) bool adjacency: distance strictly below r_comm_m, self included."""
    distance = torch.cdist(positions_m, positions_m)
    adjacency = distance < r_comm_m
    return adjacency | torch.eye(positions_m.shape[-2], dtype=torch.bool, device=positions_m.device)


def checked_adjacency(adjacency: torch.Tensor, n_robots: int) -> torch.Tensor:
    """Validate a given adjacency (bool, symmetric, (..., n, n)) and put every robot in its own neighbourhood."""
    if adjacency.shape[-2:] != (n_robots, n_robots):
        raise ValueError(f"adjacency must end in ({n_robots}, {n_robots}), got {tuple(adjacency.shape)}")
    adjacency = adjacency.to(torch.bool)
    if not torch.equal(adjacency, adjacency.transpose(-1, -2)):
        raise ValueError("adjacency must be symmetric: the interaction graph is undirected (paper Sec. III)")
    return adjacency | torch.eye(n_robots, dtype=torch.bool, device=adjacency.device)


def neighbourhood_tokens(physical: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
    """Tokens t^{ij} = [q^j - q^i, p^j, g^j - q^j, c^j] for every ego i and robot j.

    physical (..., n, 4) = (q, p); context (..., n, 2 + n_extra) = (g, c). Returns (..., n, n, 6 + n_extra),
    indexed [..., i, j, :].
    """
    q = physical[..., Q]
    per_robot = torch.cat([physical[..., P], context[..., :POSITION_DIM] - q, context[..., POSITION_DIM:]], dim=-1)
    relative_q = q.unsqueeze(-3) - q.unsqueeze(-2)  # [..., i, j] = q^j - q^i
    n = physical.shape[-2]
    return torch.cat([relative_q, per_robot.unsqueeze(-3).expand(*per_robot.shape[:-2], n, *per_robot.shape[-2:])], dim=-1)


def error_state(physical: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
    """e^j = [q^j - g^j, p^j], the coordinates of the quadratic form of H^i (paper Eq. Hestimate), (..., n, 4)."""
    return torch.cat([physical[..., Q] - context[..., :POSITION_DIM], physical[..., P]], dim=-1)


def robot_features(states: torch.Tensor) -> torch.Tensor:
    """Per-robot features [q, p, g - q, c] (..., n, 6 + n_extra) for the team-level MLP and MSA ablations."""
    q = states[..., Q]
    return torch.cat([q, states[..., P], states[..., G] - q, states[..., STATE_BASE_DIM:]], dim=-1)

"""Neighbourhoods and attention tokens for the batched torch policies.

The interaction graph is undirected (paper Sec. III): [A]_ij = [A]_ji, and N^i includes i. It comes
from positions and a communication radius, or is given. The token layout and the error state are
defined in :mod:`controllers.architecture`.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from controllers.architecture import STATE_BASE_DIM
from controllers.dynamics import PHYSICAL_DIM, POSITION_DIM

Q = slice(0, POSITION_DIM)
P = slice(POSITION_DIM, PHYSICAL_DIM)
G = slice(PHYSICAL_DIM, STATE_BASE_DIM)


def adjacency_from_positions(positions_m: torch.Tensor, r_comm_m: float) -> torch.Tensor:
    """(..., n, 2) positions -> (..., n, n) bool adjacency: distance strictly below r_comm_m, self included."""
    # The direct formula is exactly symmetric; the matmul shortcut cdist takes for > 25 points is not.
    distance = torch.cdist(positions_m, positions_m, compute_mode="donot_use_mm_for_euclid_dist")
    adjacency = distance < r_comm_m
    return adjacency | torch.eye(positions_m.shape[-2], dtype=torch.bool, device=positions_m.device)


def checked_adjacency(adjacency: torch.Tensor, states: torch.Tensor) -> torch.Tensor:
    """Validate states (B, n, d) and a given adjacency (B, n, n), bool and symmetric; add the self loops."""
    if states.ndim != 3:
        raise ValueError(f"states must have shape (batch, robots, features), got {tuple(states.shape)}")
    batch, n_robots = states.shape[:2]
    if adjacency.shape != (batch, n_robots, n_robots):
        raise ValueError(f"adjacency must have shape ({batch}, {n_robots}, {n_robots}), got {tuple(adjacency.shape)}")
    adjacency = adjacency.to(torch.bool)
    if not torch.equal(adjacency, adjacency.transpose(-1, -2)):
        raise ValueError("adjacency must be symmetric: the interaction graph is undirected (paper Sec. III)")
    return adjacency | torch.eye(n_robots, dtype=torch.bool, device=adjacency.device)


def thinned_adjacency(adjacency: torch.Tensor, positions: torch.Tensor) -> torch.Tensor:
    """The thinned interaction graph (controllers/architecture.py) of a disk graph: (..., n, n) symmetric bool
    adjacency with self loops and (..., n, 2) positions (any length unit) -> its subgraph, self loops kept.

    Link i-j stays unless a witness l, a neighbour of both, is nearer to i than j is or nearer to j than i is
    (controllers/numpy_runtime.linked_neighbours decides the same link from one robot's side).
    """
    n = positions.shape[-2]
    eye = torch.eye(n, dtype=torch.bool, device=positions.device)
    distance = torch.cdist(positions, positions, compute_mode="donot_use_mm_for_euclid_dist")  # exactly symmetric
    others = adjacency & ~eye
    common = others.unsqueeze(-2) & others.unsqueeze(-3)  # [i, j, l]: l a neighbour of i and of j
    to_pair = distance.unsqueeze(-1)  # [i, j, .]: d_ij
    nearer = (distance.unsqueeze(-2) < to_pair) | (distance.unsqueeze(-3) < to_pair)  # d_il < d_ij or d_jl < d_ij
    screened = (common & nearer).any(dim=-1)
    return (adjacency & ~screened) | eye


@dataclass
class Neighbourhoods:
    """Every robot's sequence N^i in K = max |N^i| slots: slot 0 is i itself, then its neighbours.

    index[b, i, k] is the robot in slot k of robot i's sequence; valid says which slots hold a
    neighbour (the rest pad to K); reverse[b, i, k] is the slot that robot i holds in the sequence of
    robot index[b, i, k] (where Z_ji lives), valid because the graph is undirected.
    """

    index: torch.Tensor  # (B, n, K) long
    valid: torch.Tensor  # (B, n, K) bool
    reverse: torch.Tensor  # (B, n, K) long

    @property
    def others(self) -> torch.Tensor:
        """valid without slot 0: the neighbours j != i."""
        others = self.valid.clone()
        others[..., 0] = False
        return others


def neighbourhoods(adjacency: torch.Tensor, padded: bool = False) -> Neighbourhoods:
    """(B, n, n) symmetric bool adjacency with self loops -> the slot layout of :class:`Neighbourhoods`.

    K = max |N^i| of this batch, or with ``padded`` K = n: every batch of a team then has the same shapes (a
    compiled graph never sees a new one), and the extra slots are padding, as absent as any other.
    """
    n = adjacency.shape[-1]
    eye = torch.eye(n, dtype=torch.int8, device=adjacency.device)
    score = adjacency.to(torch.int8) * 2 + eye  # self 3, neighbour 2, others 0
    slots = n if padded else int(adjacency.sum(dim=-1).max())
    index = torch.sort(score, dim=-1, descending=True, stable=True).indices[..., :slots]
    valid = torch.gather(adjacency, -1, index)
    slot_of = torch.zeros(adjacency.shape, dtype=torch.long, device=adjacency.device)
    slot_of.scatter_(-1, index, torch.arange(slots, device=adjacency.device).expand_as(index))
    reverse = torch.gather(slot_of.transpose(-1, -2), -1, index)  # slot_of[b, index[b, i, k], i]
    return Neighbourhoods(index=index, valid=valid, reverse=reverse)


def gather_robots(values: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """values (B, n, *f) per robot -> (B, n, K, *f): the value of the robot in every slot."""
    batch, n, slots = index.shape
    flat = values.flatten(2)
    gathered = flat.gather(1, index.reshape(batch, n * slots, 1).expand(-1, -1, flat.shape[-1]))
    return gathered.reshape(batch, n, slots, *values.shape[2:])


def scatter_robots(values: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """values (B, n, K, f) per slot -> (B, n, f): for each robot j, the sum over every slot that holds j (the
    reverse of :func:`gather_robots`, whose gradient it is)."""
    batch, n, slots = index.shape
    flat = values.reshape(batch, n * slots, values.shape[-1])
    where = index.reshape(batch, n * slots, 1).expand(-1, -1, values.shape[-1])
    return values.new_zeros(batch, n, values.shape[-1]).scatter_add(1, where, flat)


def gather_reverse(values: torch.Tensor, hoods: Neighbourhoods) -> torch.Tensor:
    """values (B, n, K, *f) per slot -> (B, n, K, *f) with [b, i, k] = values[b, j, slot of i], j = index[b, i, k]."""
    batch, n, slots = hoods.index.shape
    flat = values.flatten(3).flatten(1, 2)
    where = (hoods.index * slots + hoods.reverse).reshape(batch, n * slots, 1).expand(-1, -1, flat.shape[-1])
    return flat.gather(1, where).reshape(values.shape)


def received_states(physical: torch.Tensor, context: torch.Tensor, hoods: Neighbourhoods,
                    noise: torch.Tensor | None = None) -> torch.Tensor:
    """x^j as robot i holds it in every slot (j = hoods.index[b, i, k]): round 1's message, (B, n, K, 6 + n_extra),
    plus ``noise`` of that shape where the network disturbed it (controllers/message_noise.py); slot 0 is i's own."""
    held = gather_robots(torch.cat([physical, context], dim=-1), hoods.index)
    return held if noise is None else held + noise


def held_tokens(held: torch.Tensor, physical: torch.Tensor) -> torch.Tensor:
    """Tokens t^{ij} = [q^j - q^i, p^j, g^j - q^j, c^j] (B, n, K, 6 + n_extra) from the states robot i holds,
    ``held`` (:func:`received_states`), and its own physical state (B, n, 4)."""
    q = held[..., Q]
    relative_q = q - physical[..., Q].unsqueeze(-2)
    return torch.cat([relative_q, held[..., P], held[..., G] - q, held[..., STATE_BASE_DIM:]], dim=-1)


def neighbourhood_tokens(physical: torch.Tensor, context: torch.Tensor, hoods: Neighbourhoods) -> torch.Tensor:
    """Tokens t^{ij} = [q^j - q^i, p^j, g^j - q^j, c^j] for every robot i and slot j, (B, n, K, 6 + n_extra).

    physical (B, n, 4) = (q, p); context (B, n, 2 + n_extra) = (g, c).
    """
    return held_tokens(received_states(physical, context, hoods), physical)


def error_state(physical: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
    """e^j = [q^j - g^j, p^j] per robot, the coordinates of the quadratic form of H^i (paper Eq. Hestimate), (B, n, 4)."""
    return torch.cat([physical[..., Q] - context[..., :POSITION_DIM], physical[..., P]], dim=-1)


def robot_features(states: torch.Tensor) -> torch.Tensor:
    """Per-robot features [q, p, g - q, c] (..., n, 6 + n_extra) for the team-level MLP and MSA ablations."""
    q = states[..., Q]
    return torch.cat([q, states[..., P], states[..., G] - q, states[..., STATE_BASE_DIM:]], dim=-1)

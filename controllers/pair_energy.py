"""A learned pairwise energy in H^i: phi_theta(|q^j - q^i|), whose shape and scale only reward sets.

With ``architecture.pair_energy`` (the hidden sizes of a small network), robot i's Hamiltonian gains

    H^i_pair = sum_{j in N^i, j != i} phi_theta(d_ij),   d_ij = sqrt(|q^j - q^i|^2 + eps^2),
    phi_theta(d) = E * softplus(MLP_theta(d / L)),

a term of Eq. Hestimate's U kind (a function of the relative state, bounded below by 0), built so that it
can be learned: a tanh network of one input, the distance, in units of L = 0.1 m (policy units), with E = 100
J per unit of softplus. L and E only set where the network's defaults start and how fast it can change;
the network can make phi any non-negative function of the distance at any scale. Its last layer starts
at zero weights, so phi starts constant and the law starts exactly as it would without it: nothing
pushes a robot away from another until training finds that it pays. eps = 1e-3 keeps the gradient defined, and zero,
when two robots coincide.

Each pair enters twice, in H^i and H^j, and the law sees it through Eq. partial_partial like every other
term of H: robot i's own share dH^i/dq^i, and dH^j/dq^i in neighbour j's round-2 message. So a robot that
does not hear j has no share of it from j, and a neighbour masked out of N^i leaves nothing of the term.

The gradient is written out (forward mode through the layers: dz = W dx), so that dH/dx stays a plain
function of the weights (controllers/attention.py says why). :mod:`controllers.numpy_runtime` runs the same
network from the same arrays; tests hold the two equal and the gradient to finite differences.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn
from torch.nn import functional as F

DISTANCE_UNIT_M = 0.1
"""L: the network's input is d_ij / L (policy units)."""
ENERGY_UNIT_J = 100.0
"""E: phi = E softplus(network output)."""
INITIAL_OUTPUT_BIAS = 0.0
"""The last layer's bias at initialisation (its weights start at 0): phi starts flat at E softplus(0) = 69 J, where
its slope in the network's output is steepest (E / 2), so that the first updates that find a repulsion worth having
can make one."""
COINCIDENT_EPS_M = 1e-3
"""eps of d_ij: the distance of two coincident robots."""


class PairEnergy(nn.Module):
    """phi_theta(d) of the module docstring, with its gradient with respect to the relative position."""

    def __init__(self, hidden: Sequence[int]):
        super().__init__()
        sizes = (1, *hidden, 1)
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes[:-1], sizes[1:]))
        with torch.no_grad():
            self.layers[-1].weight.zero_()
            self.layers[-1].bias.fill_(INITIAL_OUTPUT_BIAS)

    def forward(self, relative: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """relative (..., 2) = q^j - q^i in policy units -> (phi (...), d phi / d relative (..., 2))."""
        distance = torch.sqrt(relative.square().sum(dim=-1, keepdim=True) + COINCIDENT_EPS_M**2)
        x = distance / DISTANCE_UNIT_M
        dx = torch.full_like(x, 1.0 / DISTANCE_UNIT_M)  # d x / d distance
        for layer in self.layers[:-1]:
            x = torch.tanh(layer(x))
            dx = (1.0 - x.square()) * F.linear(dx, layer.weight)
        last = self.layers[-1]
        out = last(x)
        d_out = F.linear(dx, last.weight)
        phi = ENERGY_UNIT_J * F.softplus(out)
        d_phi = ENERGY_UNIT_J * torch.sigmoid(out) * d_out / distance  # d phi / d distance, over the distance
        return phi.squeeze(-1), d_phi * relative

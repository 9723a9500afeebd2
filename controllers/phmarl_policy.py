"""The pH-MARL policy, batched over environments (torch): the IDA-PBC law with learned J, R and H.

This is the implementation that trains. Robots and Robotarium packages run the same law through
:mod:`controllers.numpy_runtime` and :mod:`controllers.three_rounds`; tests hold the three equal.

Per robot i and neighbour j in N^i (the paper's equations, with the choices of
:mod:`controllers.architecture`):

- Z^R_ij = diag(x_W^{ij}) from the R trunk, x_W > 0 (softplus): R_ij = -(Z^R_ij + Z^R_ji) for j != i,
  R_ii = Z^R_ii + sum_{j != i} (Z^R_ij + Z^R_ji)                                   (Eq. Restimate)
  R is a block weighted Laplacian plus a non-negative diagonal: positive semidefinite for any input.
- Z^J_ij a full 4 x 4 block from the J trunk (d_W = 16 = n_x^2, as Appendix A sizes it),
  J_ij = Z^J_ij - (Z^J_ji)^T                                                          (Eq. Jestimate)
  The transpose makes full blocks skew (J_ji = -J_ij^T); for diagonal blocks it is the paper's
  formula. Full blocks are needed: a diagonal J cannot turn dH/dq into a force, and J_ii = Z_ii - Z_ii^T
  is the robot's own q-p coupling, J_ij (j != i) the inter-robot one.
- H^i = e^T diag(vec Z^M_i) e + 1^T Z^U_i 1 over the neighbourhood's error states e^j (Eq. Hestimate).
  Appendix A sizes H as one trunk with d_W = 25: its first 4 outputs per token are diag Z^M (softplus,
  > 0, so the quadratic form is PSD) and the other 21 are Z^U (swish, bounded below), whence
  H^i >= -0.2785 * 21 |N^i|.
- dH/dx^i = sum_{j in N^i} dH^j/dx^i (Eq. partial_partial), by autograd here.
- mu^i = F^+ ( sum_j (J_ij - R_ij) dH/dx^j - (J^i - R^i) dH^i_open/dx^i )
  (Eq. open_loop_intro_controller_ind_distributed) with the damped double integrator of
  :mod:`controllers.dynamics`: F^+ = [0, I], and the cancelled open-loop term is -b p^i / m.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F

from controllers.architecture import PolicyArchitecture
from controllers.attention import AttentionTrunk
from controllers.dynamics import PHYSICAL_DIM, DampedDoubleIntegrator
from controllers.neighbourhood import P, checked_adjacency, error_state, neighbourhood_tokens

SWISH_MINIMUM = -0.2784645427610738
"""min_x x sigmoid(x): the lower bound of every U output, hence of H^i per output and neighbour."""


@dataclass
class PolicyOutput:
    """A mean policy's output: the pre-tanh mean action mu (..., n, 2), and for pH-MARL its port terms."""

    mean: torch.Tensor
    dH_dx: torch.Tensor | None = None
    """dH_theta/dx^i with respect to (q^i, p^i), (..., n, 4)."""
    hamiltonians: torch.Tensor | None = None
    """H^i_theta per robot, (..., n)."""


@dataclass
class PortTerms:
    """The neighbourhood encodings of paper Eqs. Restimate, Jestimate and Hestimate, indexed [..., i, j]."""

    z_r: torch.Tensor  # (..., n, n, 4): diagonal of Z^R_ij
    z_j: torch.Tensor  # (..., n, n, 4, 4): Z^J_ij
    hamiltonians: torch.Tensor  # (..., n): H^i
    adjacency: torch.Tensor  # (..., n, n) bool, self included


def split_state(states: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """x^j -> (physical (q, p), context (g, c)); see :mod:`controllers.architecture`."""
    return states[..., :PHYSICAL_DIM], states[..., PHYSICAL_DIM:]


class PHMARLPolicy(nn.Module):
    """Mean policy mu_theta of pH-MARL for any team size."""

    def __init__(self, architecture: PolicyArchitecture):
        super().__init__()
        self.architecture = architecture
        a = architecture
        self.model = DampedDoubleIntegrator(a.mass_kg, a.drag_per_step, a.dt_s)
        self.trunk_R = AttentionTrunk(a.token_dim, a.trunk_R.r, (*a.trunk_R.d_hidden, PHYSICAL_DIM), "softplus")
        self.trunk_J = AttentionTrunk(a.token_dim, a.trunk_J.r, (*a.trunk_J.d_hidden, PHYSICAL_DIM**2), "swish")
        self.trunk_H = AttentionTrunk(a.token_dim, a.trunk_H.r, (*a.trunk_H.d_hidden, PHYSICAL_DIM + a.u_outputs), "identity")

    def port_terms(self, physical: torch.Tensor, context: torch.Tensor, adjacency: torch.Tensor,
                   differentiable_blocks: bool = True) -> PortTerms:
        """Z^R, Z^J and H^i for every robot's neighbourhood (round 1 of the protocol, all robots at once).

        ``differentiable_blocks=False`` computes Z^R and Z^J without recording their graph (inference).
        """
        tokens = neighbourhood_tokens(physical, context)
        with torch.set_grad_enabled(torch.is_grad_enabled() and differentiable_blocks):
            z_r = self.trunk_R(tokens, adjacency)
            z_j = self.trunk_J(tokens, adjacency).unflatten(-1, (PHYSICAL_DIM, PHYSICAL_DIM))
        z_h = self.trunk_H(tokens, adjacency)
        keep = adjacency.to(z_h.dtype).unsqueeze(-1)
        z_m = F.softplus(z_h[..., :PHYSICAL_DIM]) * keep
        z_u = F.silu(z_h[..., PHYSICAL_DIM:]) * keep
        error = error_state(physical, context).unsqueeze(-3)  # [..., i, j] = e^j
        hamiltonians = (z_m * error.square()).sum(dim=(-1, -2)) + z_u.sum(dim=(-1, -2))
        return PortTerms(z_r=z_r, z_j=z_j, hamiltonians=hamiltonians, adjacency=adjacency)

    def hamiltonian_gradient(self, physical: torch.Tensor, context: torch.Tensor, adjacency: torch.Tensor,
                             create_graph: bool) -> tuple[PortTerms, torch.Tensor]:
        """Port terms and dH_theta/dx (Eq. partial_partial) for H_theta = sum_i H^i (Eq. individual_Hi)."""
        with torch.enable_grad():
            if not physical.requires_grad:
                physical = physical.detach().requires_grad_(True)
            terms = self.port_terms(physical, context, adjacency, differentiable_blocks=create_graph)
            (dH_dx,) = torch.autograd.grad(terms.hamiltonians.sum(), physical, create_graph=create_graph)
        return terms, dH_dx

    @staticmethod
    def dissipation_weights(terms: PortTerms) -> tuple[torch.Tensor, torch.Tensor]:
        """(diag Z^R_ii (..., n, 4), diag(Z^R_ij + Z^R_ji) for neighbours j != i (..., n, n, 4)): Eq. Restimate."""
        adjacency = terms.adjacency.to(terms.z_r.dtype)
        eye = torch.eye(adjacency.shape[-1], dtype=adjacency.dtype, device=adjacency.device)
        pair = (terms.z_r + terms.z_r.transpose(-2, -3)) * (adjacency * (1 - eye)).unsqueeze(-1)
        own = torch.diagonal(terms.z_r, dim1=-3, dim2=-2).transpose(-1, -2)
        return own, pair

    @staticmethod
    def interconnection_blocks(terms: PortTerms) -> torch.Tensor:
        """J_ij = Z^J_ij - (Z^J_ji)^T for neighbours, 0 elsewhere, (..., n, n, 4, 4): Eq. Jestimate."""
        adjacency = terms.adjacency.to(terms.z_j.dtype)
        return (terms.z_j - terms.z_j.transpose(-3, -4).transpose(-1, -2)) * adjacency[..., None, None]

    @classmethod
    def closed_loop_flow(cls, terms: PortTerms, dH_dx: torch.Tensor) -> torch.Tensor:
        """sum_j (J_ij - R_ij) dH/dx^j for every robot i, without assembling the dense matrices."""
        own, pair = cls.dissipation_weights(terms)
        difference = dH_dx.unsqueeze(-2) - dH_dx.unsqueeze(-3)  # [..., i, j] = dH/dx^i - dH/dx^j
        r_flow = own * dH_dx + (pair * difference).sum(dim=-2)
        j_flow = (cls.interconnection_blocks(terms) @ dH_dx.unsqueeze(-3).unsqueeze(-1)).squeeze(-1).sum(dim=-2)
        return j_flow - r_flow

    def forward(self, states: torch.Tensor, adjacency: torch.Tensor, create_graph: bool = False) -> PolicyOutput:
        """states (..., n, 6 + n_extra), adjacency (..., n, n) -> mean action mu (..., n, 2) and port terms."""
        adjacency = checked_adjacency(adjacency, states.shape[-2])
        physical, context = split_state(states)
        terms, dH_dx = self.hamiltonian_gradient(physical, context, adjacency, create_graph)
        flow = self.closed_loop_flow(terms, dH_dx)
        momentum = physical[..., P]
        cancelled = -self.model.damping_n_s_per_m * momentum / self.model.mass_kg  # F^+ (J^i - R^i) dH^i/dx^i
        mean = flow[..., P] - cancelled
        return PolicyOutput(mean=mean, dH_dx=dH_dx, hamiltonians=terms.hamiltonians)

    def port_matrices(self, states: torch.Tensor, adjacency: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The dense J_theta and R_theta of the team, (..., 4n, 4n), for inspection and tests."""
        adjacency = checked_adjacency(adjacency, states.shape[-2])
        physical, context = split_state(states)
        terms = self.port_terms(physical, context, adjacency)
        n = states.shape[-2]
        eye = torch.eye(n, dtype=states.dtype, device=states.device)
        own, pair = self.dissipation_weights(terms)
        r_diag_blocks = torch.diag_embed(own + pair.sum(dim=-2)).unsqueeze(-3)  # (..., n, 1, 4, 4)
        r_blocks = -torch.diag_embed(pair) + eye[..., None, None] * r_diag_blocks
        j_blocks = self.interconnection_blocks(terms)

        def dense(blocks: torch.Tensor) -> torch.Tensor:
            return blocks.transpose(-2, -3).reshape(*blocks.shape[:-4], n * PHYSICAL_DIM, n * PHYSICAL_DIM)

        return dense(j_blocks), dense(r_blocks)

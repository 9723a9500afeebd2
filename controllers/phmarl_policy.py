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
  H^i >= -0.2785 * 21 |N^i|. With ``architecture.potential = "goal_gated"`` neighbour j's Z^U outputs are
  weighted by |e^j|^2 / (c^2 + |e^j|^2) (c: ``architecture.goal_gate_length``): the goals are then an equilibrium
  by construction.
- dH/dx^i = sum_{j in N^i} dH^j/dx^i (Eq. partial_partial), by the written reverse pass of
  :meth:`PHMARLPolicy.hamiltonian_gradient` (the H trunk's :meth:`~controllers.attention.AttentionTrunk.input_gradient`,
  then the tokens' and error states' chain rule back to (q, p)), plus, with
  ``architecture.separation_gain`` k_s > 0, robot i's part of the separation energy's gradient
  dH_sep/dq^i = -2 k_s sum_j max(0, d_s - |q^i - q^j|) (q^i - q^j) / |q^i - q^j| over every robot it
  hears (the disk graph): :func:`separation_gradient`.
- With ``architecture.pair_energy``, H^i also holds a learned pairwise energy sum_{j != i} phi_theta(|q^j - q^i|)
  (:mod:`controllers.pair_energy`), whose gradient joins the tokens' relative-position part of the reverse pass;
  with ``pair_energy_gate = "goal"`` that sum is weighted by robot i's own goal gate g(e^i). With
  ``pair_energy_graph = "heard"`` it sums over every robot i hears instead (:meth:`PHMARLPolicy.heard_pair_terms`).
- With ``architecture.kinetic_energy = "physical"``, e^j = q^j - g^j in the quadratic form and the gates, and H^i
  holds |p^i|^2 / 2m, so that dH/dp^i = p^i / m plus what reaches p^i through the tokens.
- With ``architecture.interconnection = "own"``, J_ij = 0 for j != i (J_ii stays).
- With ``noise`` (:mod:`controllers.message_noise`), each robot computes from its messages as they reached it: x^j in
  its tokens and error states (round 1), dH^j/dx^i, Z^R_ji and Z^J_ji (round 2), dH/dx^j in its flow (round 3).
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
from controllers.attention import AttentionTrunk, silu_derivative
from controllers.dynamics import PHYSICAL_DIM, POSITION_DIM, DampedDoubleIntegrator
from controllers.message_noise import MessageNoise
from controllers.neighbourhood import (P, Q, Neighbourhoods, checked_adjacency, error_state, gather_reverse, gather_robots,
                                       held_tokens, neighbourhoods, received_states, scatter_robots)
from controllers.pair_energy import PairEnergy

SWISH_MINIMUM = -0.2784645427610738
"""min_x x sigmoid(x): the lower bound of every U output, hence of H^i per output and neighbour."""


def goal_gate(squared_norm: torch.Tensor, c2: float) -> tuple[torch.Tensor, torch.Tensor]:
    """g = s / (c^2 + s) of s = |e|^2 and dg/ds = c^2 / (c^2 + s)^2 (``architecture.goal_gate_length`` c)."""
    shifted = c2 + squared_norm
    return squared_norm / shifted, c2 / shifted.square()


@dataclass
class PolicyOutput:
    """A mean policy's output: the pre-tanh mean action mu (..., n, 2), and for pH-MARL its port terms."""

    mean: torch.Tensor
    dH_dx: torch.Tensor | None = None
    """dH_theta/dx^i with respect to (q^i, p^i), (..., n, 4)."""
    hamiltonians: torch.Tensor | None = None
    """H^i_theta per robot, (..., n): the learned terms (the separation energy is in dH_dx, not here)."""


@dataclass
class PortTerms:
    """The neighbourhood encodings of paper Eqs. Restimate, Jestimate and Hestimate, per robot i and slot k."""

    z_r: torch.Tensor  # (B, n, K, 4): diagonal of Z^R_ij, j = hoods.index[b, i, k]
    z_j: torch.Tensor  # (B, n, K, 4, 4): Z^J_ij
    hamiltonians: torch.Tensor  # (B, n): H^i
    hoods: Neighbourhoods
    noise: MessageNoise | None = None  # what the network added to the messages each robot received; None: nothing


def separation_gradient(positions: torch.Tensor, heard: torch.Tensor, gain: float, distance_m: float) -> torch.Tensor:
    """dH_sep/dx^i (..., n, 4) of H_sep = gain sum_{i<j heard} max(0, distance_m - |q^i - q^j|)^2, for positions
    (..., n, 2) in policy units and the symmetric bool graph ``heard`` (..., n, n) (its diagonal is ignored)."""
    offsets = positions.unsqueeze(-2) - positions.unsqueeze(-3)  # [i, j] = q^i - q^j
    distances = torch.linalg.vector_norm(offsets, dim=-1)
    eye = torch.eye(positions.shape[-2], dtype=torch.bool, device=positions.device)
    shortfall = (distance_m - distances).clamp_min(0.0) * (heard & ~eye).to(positions.dtype)
    push = (-2.0 * gain * shortfall / distances.clamp_min(1e-9)).unsqueeze(-1) * offsets
    return torch.cat([push.sum(dim=-2), torch.zeros_like(positions)], dim=-1)


def split_state(states: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """x^j -> (physical (q, p), context (g, c)); see :mod:`controllers.architecture`."""
    return states[..., :PHYSICAL_DIM], states[..., PHYSICAL_DIM:]


class PHMARLPolicy(nn.Module):
    """Mean policy mu_theta of pH-MARL for any team size."""

    def __init__(self, architecture: PolicyArchitecture):
        super().__init__()
        self.architecture = architecture
        a = architecture
        self.model = DampedDoubleIntegrator(a.mass_kg, a.drag_per_step, a.dt_s, a.max_speed_m_s)
        self.trunk_R = AttentionTrunk(a.token_dim, a.trunk_R.r, (*a.trunk_R.d_hidden, PHYSICAL_DIM), "softplus")
        self.trunk_J = AttentionTrunk(a.token_dim, a.trunk_J.r, (*a.trunk_J.d_hidden, PHYSICAL_DIM**2), "swish")
        self.trunk_H = AttentionTrunk(a.token_dim, a.trunk_H.r, (*a.trunk_H.d_hidden, PHYSICAL_DIM + a.u_outputs), "identity")
        self.pair_energy = PairEnergy(a.pair_energy) if a.pair_energy else None

    def error_states(self, physical: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
        """e^j = [q^j - g^j, p^j] (..., 4), the coordinates of H^i's quadratic form and of the goal gates; with
        ``kinetic_energy = "physical"`` the momenta are 0 there (they enter H^i only as i's own kinetic energy)."""
        error = error_state(physical, context)
        if self.architecture.kinetic_energy == "physical":
            error = torch.cat([error[..., Q], torch.zeros_like(error[..., P])], dim=-1)
        return error

    def port_terms(self, physical: torch.Tensor, context: torch.Tensor, hoods: Neighbourhoods,
                   differentiable_blocks: bool = True) -> PortTerms:
        """Z^R, Z^J and H^i for every robot's neighbourhood (round 1 of the protocol, all robots at once).

        ``differentiable_blocks=False`` computes Z^R and Z^J without recording their graph (inference).
        """
        return self._port_terms(physical, context, hoods, differentiable_blocks)[0]

    def _port_terms(self, physical: torch.Tensor, context: torch.Tensor, hoods: Neighbourhoods,
                    differentiable_blocks: bool, with_gradient: bool = False,
                    noise: MessageNoise | None = None) -> tuple[PortTerms, torch.Tensor | None]:
        """Port terms, and with ``with_gradient`` dH_theta/dx by the written reverse pass (else None); ``noise``: what
        the network added to the messages of rounds 1 and 2, each robot computing from what it received."""
        held = received_states(physical, context, hoods, None if noise is None else noise.state)  # x^j in every slot
        tokens = held_tokens(held, physical)
        with torch.set_grad_enabled(torch.is_grad_enabled() and differentiable_blocks):
            z_r = self.trunk_R(tokens, hoods.valid)
            z_j = self.trunk_J(tokens, hoods.valid).unflatten(-1, (PHYSICAL_DIM, PHYSICAL_DIM))
        z_h, tape = self.trunk_H.forward_taped(tokens, hoods.valid)
        keep = hoods.valid.to(z_h.dtype).unsqueeze(-1)
        raw_m, raw_u = z_h[..., :PHYSICAL_DIM], z_h[..., PHYSICAL_DIM:]
        z_m = F.softplus(raw_m) * keep
        z_u = F.silu(raw_u) * keep
        error = self.error_states(held[..., :PHYSICAL_DIM], held[..., PHYSICAL_DIM:])  # e^j in every slot
        physical_kinetic = self.architecture.kinetic_energy == "physical"
        squared_error = error.square()
        potentials = z_u.sum(dim=-1)
        gate = d_gate = None  # the goal gate g(e^j) and dg/d|e^j|^2
        c2 = self.architecture.goal_gate_length ** 2
        if self.architecture.potential == "goal_gated":
            squared_norm = squared_error.sum(dim=-1)
            gate, d_gate = goal_gate(squared_norm, c2)
        gated = potentials if gate is None else potentials * gate
        hamiltonians = (z_m * squared_error).sum(dim=(-1, -2)) + gated.sum(dim=-1)
        d_pair = None  # d H^i_pair / d (q^j - q^i) per slot
        d_own_error = None  # d H^i_pair / d e^i through the pair energy's goal gate
        if self.pair_energy is not None and self.architecture.pair_energy_graph == "linked":
            others = hoods.others.to(z_h.dtype)
            pair, d_pair = self.pair_energy(tokens[..., Q])
            pair_sum = (pair * others).sum(dim=-1)
            d_pair = d_pair * others.unsqueeze(-1)
            if self.architecture.pair_energy_gate == "goal":  # g(e^i), e^i in slot 0 (robot i itself)
                own_norm = squared_error[..., 0, :].sum(dim=-1)
                own_gate, d_own_gate = goal_gate(own_norm, c2)
                d_own_error = (2.0 * pair_sum * d_own_gate).unsqueeze(-1) * error[..., 0, :]
                pair_sum, d_pair = own_gate * pair_sum, d_pair * own_gate[..., None, None]
            hamiltonians = hamiltonians + pair_sum
        if physical_kinetic:
            hamiltonians = hamiltonians + physical[..., P].square().sum(dim=-1) / (2.0 * self.architecture.mass_kg)
        terms = PortTerms(z_r=z_r, z_j=z_j, hamiltonians=hamiltonians, hoods=hoods, noise=noise)
        if not with_gradient:
            return terms, None
        # Reverse pass of H_theta = sum_i H^i: into the trunk's outputs, through the trunk to the tokens, then with
        # the error states' own terms back to each robot's (q, p) (Eq. partial_partial: every slot holding j adds).
        potential_weight = keep if gate is None else gate.unsqueeze(-1) * keep
        d_z_h = torch.cat([squared_error * torch.sigmoid(raw_m) * keep, potential_weight * silu_derivative(raw_u)], dim=-1)
        d_tokens = self.trunk_H.input_gradient(tape, d_z_h)
        d_error = 2.0 * z_m * error if gate is None else 2.0 * (z_m + (potentials * d_gate).unsqueeze(-1)) * error
        if d_own_error is not None:
            d_error = d_error + torch.cat([d_own_error.unsqueeze(-2), torch.zeros_like(d_error[..., 1:, :])], dim=-2)
        # t^{ij} = [q^j - q^i, p^j, g^j - q^j, c^j] and e^j = [q^j - g^j, p^j]
        d_relative, d_momentum, d_goal = d_tokens[..., Q], d_tokens[..., P], d_tokens[..., PHYSICAL_DIM:PHYSICAL_DIM + 2]
        if d_pair is not None:
            d_relative = d_relative + d_pair
        per_slot = torch.cat([d_relative - d_goal + d_error[..., Q], d_momentum + d_error[..., P]], dim=-1)
        own = d_relative.sum(dim=-2)
        dH_dx = scatter_robots(per_slot, hoods.index) - torch.cat([own, torch.zeros_like(own)], dim=-1)
        if noise is not None:  # round 2: each dH^j/dx^i as robot i received it
            dH_dx = dH_dx + noise.dH_dx.sum(dim=-2)
        if physical_kinetic:
            dH_dx = dH_dx + torch.cat([torch.zeros_like(own), physical[..., P] / self.architecture.mass_kg], dim=-1)
        return terms, dH_dx

    def hamiltonian_gradient(self, physical: torch.Tensor, context: torch.Tensor, hoods: Neighbourhoods,
                             create_graph: bool, noise: MessageNoise | None = None) -> tuple[PortTerms, torch.Tensor]:
        """Port terms and dH_theta/dx (Eq. partial_partial) for H_theta = sum_i H^i (Eq. individual_Hi), by the written
        reverse pass; ``create_graph``: dH/dx differentiable in the weights (training). Tests hold it equal to
        torch.autograd's, and its weight gradients to autograd's double backward."""
        with torch.set_grad_enabled(torch.is_grad_enabled() and create_graph):
            return self._port_terms(physical, context, hoods, differentiable_blocks=create_graph, with_gradient=True,
                                    noise=noise)

    @staticmethod
    def dissipation_weights(terms: PortTerms) -> tuple[torch.Tensor, torch.Tensor]:
        """(diag Z^R_ii (B, n, 4), diag(Z^R_ij + Z^R_ji) per slot, zero at i itself and padding (B, n, K, 4)): Eq. Restimate,
        Z^R_ji as robot i received it."""
        received = gather_reverse(terms.z_r, terms.hoods)
        if terms.noise is not None:
            received = received + terms.noise.z_r
        pair = (terms.z_r + received) * terms.hoods.others.unsqueeze(-1).to(terms.z_r.dtype)
        return terms.z_r[:, :, 0], pair

    def interconnection_blocks(self, terms: PortTerms) -> torch.Tensor:
        """J_ij = Z^J_ij - (Z^J_ji)^T per slot, zero in padding (and for j != i with ``interconnection = "own"``),
        (B, n, K, 4, 4): Eq. Jestimate."""
        valid = terms.hoods.valid
        if self.architecture.interconnection == "own":
            valid = valid & ~terms.hoods.others  # slot 0, i itself
        valid = valid.to(terms.z_j.dtype)[..., None, None]
        received = gather_reverse(terms.z_j, terms.hoods)  # Z^J_ji as robot i received it
        if terms.noise is not None:
            received = received + terms.noise.z_j
        return (terms.z_j - received.transpose(-1, -2)) * valid

    def closed_loop_flow(self, terms: PortTerms, dH_dx: torch.Tensor) -> torch.Tensor:
        """sum_j (J_ij - R_ij) dH/dx^j for every robot i, without assembling the dense matrices (dH/dx^j as robot i
        received it in round 3)."""
        own, pair = self.dissipation_weights(terms)
        neighbour_gradients = gather_robots(dH_dx, terms.hoods.index)
        if terms.noise is not None:
            neighbour_gradients = neighbour_gradients + terms.noise.round3
        r_flow = own * dH_dx + (pair * (dH_dx.unsqueeze(-2) - neighbour_gradients)).sum(dim=-2)
        j_flow = (self.interconnection_blocks(terms) @ neighbour_gradients.unsqueeze(-1)).squeeze(-1).sum(dim=-2)
        return j_flow - r_flow

    def forward(self, states: torch.Tensor, adjacency: torch.Tensor, create_graph: bool = False,
                heard: torch.Tensor | None = None, hoods: Neighbourhoods | None = None,
                noise: MessageNoise | None = None) -> PolicyOutput:
        """states (B, n, 6 + n_extra), adjacency (B, n, n) -> mean action mu (B, n, 2) and port terms.

        ``create_graph=True`` keeps dH/dx differentiable in the weights (training); False is inference.
        ``heard`` (B, n, n): the disk graph the separation energy and a pair energy on the heard graph sum over
        where ``adjacency`` is a thinned one; None: ``adjacency``. ``hoods``: the neighbourhoods of ``adjacency``, when the caller has them (checked
        and laid out already, e.g. padded). ``noise``: what the network added to every message robot i received, in
        ``hoods``' slots (controllers/message_noise.py); None: every message as sent.
        """
        if hoods is None:
            hoods = neighbourhoods(checked_adjacency(adjacency, states))
        physical, context = split_state(states)
        terms, dH_dx = self.hamiltonian_gradient(physical, context, hoods, create_graph, noise)
        a = self.architecture
        if heard is None:
            heard = adjacency
        if a.separation_gain > 0.0:
            dH_dx = dH_dx + separation_gradient(physical[..., :POSITION_DIM], heard, a.separation_gain, a.separation_distance_m)
        hamiltonians = terms.hamiltonians
        if self.pair_energy is not None and a.pair_energy_graph == "heard":
            pair_energy, pair_gradient = self.heard_pair_terms(physical, context, heard)
            hamiltonians, dH_dx = hamiltonians + pair_energy, dH_dx + pair_gradient
        flow = self.closed_loop_flow(terms, dH_dx)
        mean = flow[..., P] - self.model.open_loop_force(physical[..., P])
        return PolicyOutput(mean=mean, dH_dx=dH_dx, hamiltonians=hamiltonians)

    def heard_pair_terms(self, physical: torch.Tensor, context: torch.Tensor,
                         heard: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``pair_energy_graph = "heard"``: H^i's pair share g(e^i) sum_j phi(d_ij) over the robots j that i hears
        (``heard`` (B, n, n), its diagonal ignored) and every robot's d/dx^i of the whole pair energy, (B, n) and
        (B, n, 4): each pair weighted g(e^i) + g(e^j) (2 ungated, for H^i's share and H^j's), plus dg(e^i)/dx^i sum_j
        phi(d_ij). Each robot computes it from round-1 states alone, as the numpy runtime does; on the disk graph it
        is the linked graph's pair term, reverse pass and round-2 shares together. The states are those sent: message
        noise (round 1) does not reach it, as it does not reach the separation energy."""
        positions = physical[..., Q]
        relative = positions.unsqueeze(-3) - positions.unsqueeze(-2)  # [i, j] = q^j - q^i
        phi, d_phi = self.pair_energy(relative)
        eye = torch.eye(positions.shape[-2], dtype=torch.bool, device=positions.device)
        others = (heard & ~eye).to(phi.dtype)
        phi, d_phi = phi * others, d_phi * others.unsqueeze(-1)
        pair_sum = phi.sum(dim=-1)
        if self.architecture.pair_energy_gate != "goal":
            push = -2.0 * d_phi.sum(dim=-2)
            return pair_sum, torch.cat([push, torch.zeros_like(push)], dim=-1)
        error = self.error_states(physical, context)
        gates, d_gates = goal_gate(error.square().sum(dim=-1), self.architecture.goal_gate_length ** 2)
        weights = gates.unsqueeze(-1) + gates.unsqueeze(-2)  # [i, j] = g(e^i) + g(e^j)
        push = -(weights.unsqueeze(-1) * d_phi).sum(dim=-2)
        gradient = torch.cat([push, torch.zeros_like(push)], dim=-1) + (2.0 * pair_sum * d_gates).unsqueeze(-1) * error
        return gates * pair_sum, gradient

    def port_matrices(self, states: torch.Tensor, adjacency: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The dense J_theta and R_theta of the team, (B, 4n, 4n), for inspection and tests."""
        hoods = neighbourhoods(checked_adjacency(adjacency, states))
        terms = self.port_terms(*split_state(states), hoods)
        batch, n, slots = hoods.index.shape
        own, pair = self.dissipation_weights(terms)
        r_slots = -torch.diag_embed(pair)
        r_slots[:, :, 0] = torch.diag_embed(own + pair.sum(dim=-2))

        def dense(blocks: torch.Tensor) -> torch.Tensor:
            full = blocks.new_zeros(batch, n, n, PHYSICAL_DIM * PHYSICAL_DIM)
            where = hoods.index.unsqueeze(-1).expand(-1, -1, -1, PHYSICAL_DIM * PHYSICAL_DIM)
            full.scatter_(2, where, blocks.flatten(-2))
            full = full.unflatten(-1, (PHYSICAL_DIM, PHYSICAL_DIM))
            return full.transpose(-2, -3).reshape(batch, n * PHYSICAL_DIM, n * PHYSICAL_DIM)

        return dense(self.interconnection_blocks(terms)), dense(r_slots)

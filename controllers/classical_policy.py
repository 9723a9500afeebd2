"""The classical baselines as policies: PD to the goal, and PD plus the separation energy, with nothing learned.

Both are the IDA-PBC law of :mod:`controllers.phmarl_policy` with hand-set J, R and H instead of learned ones,
so that they run through everything a pH-MARL checkpoint runs through (the three rounds, the robot
runtime, agents, fast mode, packages, VMAS evaluation) and differ from the policy in nothing but the terms:

    H^i = k_p |q^i - g^i|^2 / 2 + |p^i|^2 / (2 m)        (+ the separation energy with separation_gain k_s > 0)
    J_ii = [[0, I], [-I, 0]],   R_ii = diag(0, 0, k_d, k_d),   J_ij = R_ij = 0 for j != i

whence mu^i = -k_p (q^i - g^i) - k_d p^i / m - dH_sep/dq^i + b p^i / m (the last term cancels the model's drag,
as for every policy here): a PD controller on the damped double integrator, critically damped with the
default k_d = 2 sqrt(k_p m), and with k_s > 0 the repulsion of each robot it hears within d_s.
The law's time is the policy's (``dt_s``, ``time_scale``), its force is squashed as every policy's is,
s tanh(mu). Its gains are ``goal_stiffness_n_per_m``, ``goal_damping_n_s_per_m`` and ``separation_gain``
(controllers/architecture.py). :mod:`controllers.numpy_runtime` computes the same terms (tests hold them equal).
"""

from __future__ import annotations

import math

import torch
from torch import nn

from controllers.architecture import PolicyArchitecture
from controllers.dynamics import PHYSICAL_DIM, POSITION_DIM, DampedDoubleIntegrator
from controllers.message_noise import MessageNoise
from controllers.neighbourhood import Neighbourhoods, error_state
from controllers.phmarl_policy import PHMARLPolicy, PortTerms


def goal_damping(architecture: PolicyArchitecture) -> float:
    """k_d: as set, or critical damping 2 sqrt(k_p m)."""
    if architecture.goal_damping_n_s_per_m is not None:
        return architecture.goal_damping_n_s_per_m
    return 2.0 * math.sqrt(architecture.goal_stiffness_n_per_m * architecture.mass_kg)


class ClassicalPolicy(PHMARLPolicy):
    """The IDA-PBC law with the hand-set terms of the module docstring; it has no weights."""

    def __init__(self, architecture: PolicyArchitecture):
        nn.Module.__init__(self)
        self.architecture = architecture
        a = architecture
        self.model = DampedDoubleIntegrator(a.mass_kg, a.drag_per_step, a.dt_s, a.max_speed_m_s)
        self.pair_energy = None

    def hamiltonian_gradient(self, physical: torch.Tensor, context: torch.Tensor, hoods: Neighbourhoods,
                             create_graph: bool, noise: MessageNoise | None = None) -> tuple[PortTerms, torch.Tensor]:
        if noise is not None:  # training's [impairment] is for pH-MARL alone (training/training_config.py)
            raise ValueError("noise: the classical controllers are not trained, so they take no disturbed messages")
        a = self.architecture
        batch, n, slots = hoods.index.shape
        error = error_state(physical, context)  # [q - g, p]
        stiffness = physical.new_tensor([a.goal_stiffness_n_per_m] * POSITION_DIM + [1.0 / a.mass_kg] * POSITION_DIM)
        dH_dx = stiffness * error
        hamiltonians = 0.5 * (dH_dx * error).sum(dim=-1)
        z_r = physical.new_zeros(batch, n, slots, PHYSICAL_DIM)
        z_r[:, :, 0, POSITION_DIM:] = goal_damping(a)
        z_j = physical.new_zeros(batch, n, slots, PHYSICAL_DIM, PHYSICAL_DIM)
        z_j[:, :, 0, :POSITION_DIM, POSITION_DIM:] = torch.eye(POSITION_DIM, dtype=physical.dtype, device=physical.device)
        return PortTerms(z_r=z_r, z_j=z_j, hamiltonians=hamiltonians, hoods=hoods), dH_dx


class ClassicalStd(nn.Module):
    """The standard-deviation network of a controller that is not trained: log sigma at the middle of its range."""

    def __init__(self, architecture: PolicyArchitecture):
        super().__init__()

    def forward(self, states: torch.Tensor, adjacency: torch.Tensor, mean: torch.Tensor, **graph) -> torch.Tensor:
        return torch.zeros_like(mean)

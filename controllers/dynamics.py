"""The robots' open-loop model: the damped double integrator of VMAS, as a port-Hamiltonian system.

Owns the continuous-time J, R, F and H of one robot (paper Eq. open_loop_intro_individual) and
their relation to the discrete VMAS update. Knows nothing about networks, buses or worlds.

VMAS advances every agent once per step of ``dt_s`` as

    v <- (1 - drag) v + dt_s u / m        (drag 0.25, dt_s 0.1, m 1)

which is the forward-Euler step of the continuous-time damped double integrator

    q' = p / m,        p' = -b p / m + u,        with b = drag m / dt_s (= 2.5 N s/m).

With the state x = (q, p), p = m v the momentum, and the Hamiltonian H(x) = |p|^2 / (2 m), this is

    x' = (J - R) dH/dx + F u,   J = [[0, I], [-I, 0]],   R = [[0, 0], [0, b I]],   F = [[0], [I]],

and the pseudo-inverse of F is F^+ = [0, I]: the control law only reads the momentum rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

POSITION_DIM = 2
"""Dimension of q (planar robots)."""
PHYSICAL_DIM = 2 * POSITION_DIM
"""Dimension of the physical state x = (q, p) that the port-Hamiltonian terms act on."""

VMAS_DT_S = 0.1
VMAS_DRAG = 0.25
VMAS_MASS_KG = 1.0


@dataclass(frozen=True)
class DampedDoubleIntegrator:
    """One robot's open-loop port-Hamiltonian model (paper Eq. open_loop_intro_individual)."""

    mass_kg: float = VMAS_MASS_KG
    drag_per_step: float = VMAS_DRAG
    dt_s: float = VMAS_DT_S
    max_speed_m_s: float | None = None
    """VMAS's ``max_speed``: after the velocity update |v| is scaled down to at most this."""

    @property
    def damping_n_s_per_m(self) -> float:
        """The continuous-time damping b whose Euler step is VMAS's ``v <- (1 - drag) v``."""
        return self.drag_per_step * self.mass_kg / self.dt_s

    def interconnection(self) -> np.ndarray:
        """J^i: canonical symplectic matrix coupling q and p, shape (4, 4)."""
        eye = np.eye(POSITION_DIM)
        zero = np.zeros((POSITION_DIM, POSITION_DIM))
        return np.block([[zero, eye], [-eye, zero]])

    def dissipation(self) -> np.ndarray:
        """R^i: damping b on the momentum, shape (4, 4)."""
        r = np.zeros((PHYSICAL_DIM, PHYSICAL_DIM))
        r[POSITION_DIM:, POSITION_DIM:] = self.damping_n_s_per_m * np.eye(POSITION_DIM)
        return r

    def input_gain(self) -> np.ndarray:
        """F^i: force enters the momentum rows, shape (4, 2)."""
        return np.vstack([np.zeros((POSITION_DIM, POSITION_DIM)), np.eye(POSITION_DIM)])

    def hamiltonian_gradient(self, momentum: np.ndarray) -> np.ndarray:
        """dH^i/dx^i for H^i = |p|^2 / (2 m); ``momentum`` has shape (..., 2)."""
        momentum = np.asarray(momentum, dtype=float)
        return np.concatenate([np.zeros_like(momentum), momentum / self.mass_kg], axis=-1)

    def open_loop_force(self, momentum):
        """F^+ (J^i - R^i) dH^i/dx^i, the term IDA-PBC cancels (= -b p / m), shape (..., 2); numpy or torch."""
        return -self.damping_n_s_per_m * momentum / self.mass_kg

    def step(self, position_m: np.ndarray, velocity_m_s: np.ndarray, force_n: np.ndarray):
        """One VMAS step: velocity first (drag, then force, then the speed cap), then position with the new velocity."""
        velocity_m_s = (1.0 - self.drag_per_step) * np.asarray(velocity_m_s) + self.dt_s * np.asarray(force_n) / self.mass_kg
        if self.max_speed_m_s is not None:
            speed = np.linalg.norm(velocity_m_s, axis=-1, keepdims=True)
            velocity_m_s = velocity_m_s * np.minimum(1.0, self.max_speed_m_s / np.maximum(speed, 1e-300))
        return np.asarray(position_m) + self.dt_s * velocity_m_s, velocity_m_s

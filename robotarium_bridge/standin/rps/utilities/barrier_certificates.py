"""The barrier certificate of the real simulator's initialization phase (``create_uni_barrier_certificate``).

Importing this module sets cvxopt's *global* solver options as the real one does on import:
``show_progress`` False, ``reltol`` and ``feastol`` 1e-2, ``maxiters`` 50. Every QP a package solves
with cvxopt afterwards runs with them unless it passes its own options per call.

The certificate: each unicycle is represented by a point ``projection_distance`` ahead of it; the
single-integrator QP min ||u - u_hat||^2 subject to, for every pair, -2 (x_i - x_j)^T (u_i - u_j) <= gain h^3
with h = ||x_i - x_j||^2 - Ds^2, Ds = ``safety_radius`` + 2 x ``projection_distance``, and an octagonal
speed limit per robot (one face at ``velocity_magnitude_limit``, the other seven at limit cos(pi/8)); no
walls. A failed QP commands every robot to stop, with a warning. One robot passes unchanged.
"""

from __future__ import annotations

import warnings

import numpy as np
from cvxopt import matrix, solvers

solvers.options["show_progress"] = False
solvers.options["reltol"] = 1e-2
solvers.options["feastol"] = 1e-2
solvers.options["maxiters"] = 50

_OCTAGON = np.array([[np.cos(k * np.pi / 4), np.sin(k * np.pi / 4)] for k in range(8)])


def _speed_rows(n: int, limit: float) -> tuple[np.ndarray, np.ndarray]:
    rows = np.zeros((8 * n, 2 * n))
    for i in range(n):
        rows[8 * i:8 * i + 8, 2 * i:2 * i + 2] = _OCTAGON
    bounds = np.tile(np.r_[limit, np.full(7, limit * np.cos(np.pi / 8))], n)
    return rows, bounds


def create_si_barrier_certificate(safety_radius: float = 0.15, barrier_gain: float = 100.0, magnitude_limit: float = 0.2):
    """``certificate(dxi 2 x N, x 2+ x N) -> safe 2 x N`` single-integrator velocities."""

    def certificate(dxi: np.ndarray, x: np.ndarray) -> np.ndarray:
        n = dxi.shape[1]
        if n < 2:
            return dxi
        i, j = np.triu_indices(n, k=1)
        difference = x[:2, i] - x[:2, j]
        pair_rows = np.zeros((len(i), 2 * n))
        for axis in range(2):
            pair_rows[np.arange(len(i)), 2 * i + axis] = -2 * difference[axis]
            pair_rows[np.arange(len(i)), 2 * j + axis] = 2 * difference[axis]
        h = (difference ** 2).sum(axis=0) - safety_radius ** 2
        speed_rows, speed_bounds = _speed_rows(n, magnitude_limit)
        A = np.vstack([pair_rows, speed_rows])
        b = np.r_[barrier_gain * h ** 3, speed_bounds]
        try:
            solution = solvers.qp(matrix(2.0 * np.eye(2 * n)), matrix(-2.0 * dxi.reshape(-1, order="F")), matrix(A), matrix(b))
        except (ValueError, ArithmeticError):
            solution = None
        if solution is None or solution["status"] != "optimal":
            warnings.warn("create_si_barrier_certificate: QP failed. Commanding zero velocities.")
            return np.zeros((2, n))
        return np.reshape(np.array(solution["x"]), (2, n), order="F")

    return certificate


def create_uni_barrier_certificate(barrier_gain: float = 100.0, safety_radius: float = 0.15,
                                   projection_distance: float = 0.05, velocity_magnitude_limit: float = 0.2):
    """``certificate(dxu 2 x N, x 3 x N) -> safe 2 x N`` unicycle commands (see the module docstring)."""
    d = projection_distance
    single = create_si_barrier_certificate(safety_radius + 2 * d, barrier_gain, velocity_magnitude_limit)

    def certificate(dxu: np.ndarray, x: np.ndarray) -> np.ndarray:
        n = dxu.shape[1]
        if n < 2:
            return dxu
        c, s = np.cos(x[2]), np.sin(x[2])
        points = x[:2] + d * np.vstack([c, s])
        velocities = np.vstack([c * dxu[0] - s * d * dxu[1], s * dxu[0] + c * d * dxu[1]])
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            safe = single(velocities, points)
        if any("QP failed" in str(w.message) for w in caught):
            warnings.warn("create_uni_barrier_certificate: Safety QP failed. Commanding zero velocities.")
            return np.zeros((2, n))
        return np.vstack([c * safe[0] + s * safe[1], (-s * safe[0] + c * safe[1]) / d])

    return certificate

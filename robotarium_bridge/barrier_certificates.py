"""Barrier certificates for unicycles in a walled arena: the safety filter of agents and Robotarium packages.

Each robot i is represented by the point p_i = x_i + d (cos theta_i, sin theta_i), a projection
distance d ahead of it, whose velocity u_i is an invertible function of (v_i, w_i)
(u = [[cos, -d sin], [sin, d cos]] [v; w]). Given the commands the policy wants, the filter solves

    min sum_i ||u_i - u_i_desired||^2
    s.t. -2 (p_i - p_j)^T (u_i - u_j) <= gamma h_ij^3,   h_ij = ||p_i - p_j||^2 - Ds^2      (every pair)
         +/- u_i,x <= 0.4 gamma (X - Ds/2 -/+ p_i,x)^3, the same in y                      (every wall)
         |u_i,x|, |u_i,y| <= v_max / sqrt(2)                                                (speed)

maps u back to (v, w), and scales each (v, w) as a whole to the 12.5 rad/s wheel limit. gamma 150 and
d 0.03 are the Robotarium's unicycle-with-boundary defaults; Ds is 0.17 m instead of its 0.12 so that
the Robotarium's own check (centres shifted 0.025 m forward closer than 0.135 m) never fires. A QP that is
infeasible or fails is not silent: every robot is commanded to stop and ``FilterResult.ok`` is False
with the solver's status. One robot works too (walls and speed only).

Two solvers: casadi's ``conic`` interface (DAQP) in the testbed, and cvxopt, which the Robotarium's
servers offer, inside packages; they agree to solver tolerance (tests).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

ARENA_HALF_EXTENT_M = (1.6, 1.0)
MAX_WHEEL_RAD_S = 12.5
WHEEL_RADIUS_M = 0.016
AXLE_LENGTH_M = 0.11


@dataclass(frozen=True)
class BarrierSettings:
    safety_distance_m: float = 0.17
    gamma: float = 150.0
    projection_m: float = 0.03
    max_speed_m_s: float = 0.2
    arena_half_extent_m: tuple[float, float] = ARENA_HALF_EXTENT_M


@dataclass
class FilterResult:
    commands: np.ndarray  # (n, 2) safe [v, w]
    ok: bool
    status: str


def _wheel_scaled(commands: np.ndarray) -> np.ndarray:
    v, w = commands[:, 0], commands[:, 1]
    wheels = np.stack([(v - w * AXLE_LENGTH_M / 2), (v + w * AXLE_LENGTH_M / 2)], axis=-1) / WHEEL_RADIUS_M
    peak = np.abs(wheels).max(axis=-1, keepdims=True)
    return commands * np.minimum(1.0, MAX_WHEEL_RAD_S / np.maximum(peak, 1e-12))


def constraints(poses: np.ndarray, settings: BarrierSettings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, b, projected points): the rows A u <= b over the stacked point velocities u (2n)."""
    n = len(poses)
    d, gamma, ds = settings.projection_m, settings.gamma, settings.safety_distance_m
    points = poses[:, :2] + d * np.column_stack([np.cos(poses[:, 2]), np.sin(poses[:, 2])])
    first, second = np.triu_indices(n, k=1)
    gaps = points[first] - points[second]  # (pairs, 2)
    pair_rows = np.zeros((len(first), 2 * n))
    index = np.arange(len(first))
    for axis in (0, 1):
        pair_rows[index, 2 * first + axis] = -2 * gaps[:, axis]
        pair_rows[index, 2 * second + axis] = 2 * gaps[:, axis]
    pair_bounds = gamma * ((gaps**2).sum(axis=1) - ds**2) ** 3
    # walls, row 4 i + 2 axis + (0 for the upper wall, 1 for the lower): sign u_i,axis <= 0.4 gamma (X - Ds/2 - sign p)^3
    signs = np.tile([1.0, -1.0], 2 * n)
    columns = np.repeat(np.arange(2 * n), 2)
    half = np.repeat(np.tile(np.asarray(settings.arena_half_extent_m, float), n), 2)
    wall_rows = np.zeros((4 * n, 2 * n))
    wall_rows[np.arange(4 * n), columns] = signs
    wall_bounds = 0.4 * gamma * (half - ds / 2 - signs * points.ravel()[columns]) ** 3
    speed_bounds = np.full(4 * n, settings.max_speed_m_s / math.sqrt(2))  # the same rows as the walls': +/- u_k
    return (np.vstack([pair_rows, wall_rows, wall_rows]), np.concatenate([pair_bounds, wall_bounds, speed_bounds]),
            points)


def _to_points(poses: np.ndarray, commands: np.ndarray, d: float) -> np.ndarray:
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    return np.column_stack([c * commands[:, 0] - d * s * commands[:, 1], s * commands[:, 0] + d * c * commands[:, 1]])


def _to_unicycle(poses: np.ndarray, velocities: np.ndarray, d: float) -> np.ndarray:
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    return np.column_stack([c * velocities[:, 0] + s * velocities[:, 1], (-s * velocities[:, 0] + c * velocities[:, 1]) / d])


def solve_cvxopt(desired: np.ndarray, A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray | None, str]:
    from cvxopt import matrix, solvers

    solvers.options.update({"show_progress": False, "abstol": 1e-9, "reltol": 1e-9, "feastol": 1e-9})
    size = len(desired)
    try:
        result = solvers.qp(matrix(2.0 * np.eye(size)), matrix(-2.0 * desired), matrix(A), matrix(b))
    except (ValueError, ArithmeticError) as error:
        return None, f"cvxopt: {error}"
    if result["status"] != "optimal":
        return None, f"cvxopt: {result['status']}"
    return np.array(result["x"]).ravel(), "optimal"


@functools.lru_cache(maxsize=32)
def _casadi_solver(variables: int, rows: int):
    """A DAQP conic solver for dense problems of this size (building one costs more than a solve)."""
    import casadi

    problem = {"h": casadi.Sparsity.dense(variables, variables), "a": casadi.Sparsity.dense(rows, variables)}
    return casadi.conic("barrier", "daqp", problem, {"error_on_fail": False})


def solve_casadi(desired: np.ndarray, A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray | None, str]:
    import casadi

    size = len(desired)
    solver = _casadi_solver(size, len(A))
    solution = solver(h=casadi.DM(2.0 * np.eye(size)), g=casadi.DM(-2.0 * desired), a=casadi.DM(A),
                      lba=-casadi.inf, uba=casadi.DM(b))
    status = solver.stats().get("return_status", "")
    if not solver.stats().get("success", False):
        return None, f"casadi/daqp: {status or 'failed'}"
    x = np.array(solution["x"]).ravel()
    if not np.isfinite(x).all() or (A @ x - b).max() > 1e-5:
        return None, "casadi/daqp: infeasible"
    return x, "optimal"


SOLVERS = {"cvxopt": solve_cvxopt, "casadi": solve_casadi}


def filter_commands(poses: np.ndarray, commands: np.ndarray, settings: BarrierSettings = BarrierSettings(),
                    solver: str = "casadi") -> FilterResult:
    """The safe unicycle commands closest to ``commands`` (n, 2) for robots at ``poses`` (n, 3)."""
    poses, commands = np.asarray(poses, float), np.asarray(commands, float)
    A, b, _ = constraints(poses, settings)
    desired = _to_points(poses, commands, settings.projection_m).ravel()
    velocities, status = SOLVERS[solver](desired, A, b)
    if velocities is None:
        return FilterResult(np.zeros_like(commands), ok=False, status=status)
    safe = _to_unicycle(poses, velocities.reshape(-1, 2), settings.projection_m)
    return FilterResult(_wheel_scaled(safe), ok=True, status=status)

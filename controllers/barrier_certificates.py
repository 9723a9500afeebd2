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

The QP solver is a parameter, ``solve(desired, A, b) -> (u or None, status)``: cvxopt (``solve_cvxopt``,
the default), which the Robotarium's servers offer, inside packages; casadi's DAQP
(controllers/barrier_casadi.py) in the testbed. They agree to solver tolerance (tests). This module
imports nothing a Robotarium server lacks: packages ship it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from controllers.unicycle_mapping import projected_points
from world.gternal import ARENA_HALF_EXTENT_M, scale_to_wheel_limit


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


def constraints(poses: np.ndarray, settings: BarrierSettings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, b, projected points): the rows A u <= b over the stacked point velocities u (2n)."""
    n = len(poses)
    d, gamma, ds = settings.projection_m, settings.gamma, settings.safety_distance_m
    points = projected_points(poses, d)
    first, second = np.triu_indices(n, k=1)
    gaps = points[first] - points[second]  # (pairs, 2)
    pair_rows = np.zeros((len(first), 2 * n))
    index = np.arange(len(first))
    for axis in (0, 1):
        pair_rows[index, 2 * first + axis] = -2 * gaps[:, axis]
        pair_rows[index, 2 * second + axis] = 2 * gaps[:, axis]
    pair_bounds = gamma * ((gaps**2).sum(axis=1) - ds**2) ** 3
    box_rows, box_bounds = _box_rows(points, settings)
    return np.vstack([pair_rows, box_rows]), np.concatenate([pair_bounds, box_bounds]), points


def _box_rows(points: np.ndarray, settings: BarrierSettings) -> tuple[np.ndarray, np.ndarray]:
    """The wall rows and then the speed rows of robots at ``points`` (k, 2), over their 2k point velocities.

    Wall row 4 i + 2 axis + (0 for the upper wall, 1 for the lower): sign u_i,axis <= 0.4 gamma (X - Ds/2 - sign p)^3;
    speed rows, the same left-hand sides: +/- u_k <= v_max / sqrt(2).
    """
    k = len(points)
    gamma, ds = settings.gamma, settings.safety_distance_m
    signs = np.tile([1.0, -1.0], 2 * k)
    columns = np.repeat(np.arange(2 * k), 2)
    half = np.repeat(np.tile(np.asarray(settings.arena_half_extent_m, float), k), 2)
    wall_rows = np.zeros((4 * k, 2 * k))
    wall_rows[np.arange(4 * k), columns] = signs
    wall_bounds = 0.4 * gamma * (half - ds / 2 - signs * points.ravel()[columns]) ** 3
    speed_bounds = np.full(4 * k, settings.max_speed_m_s / math.sqrt(2))
    return np.vstack([wall_rows, wall_rows]), np.concatenate([wall_bounds, speed_bounds])


def point_velocities(poses: np.ndarray, commands: np.ndarray, d: float) -> np.ndarray:
    """(n, 3) poses and (n, 2) unicycle commands -> (n, 2) velocities (m/s) of the points ``d`` ahead (the QP's variables)."""
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    return np.column_stack([c * commands[:, 0] - d * s * commands[:, 1], s * commands[:, 0] + d * c * commands[:, 1]])


def _to_unicycle(poses: np.ndarray, velocities: np.ndarray, d: float) -> np.ndarray:
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    return np.column_stack([c * velocities[:, 0] + s * velocities[:, 1], (-s * velocities[:, 0] + c * velocities[:, 1]) / d])


QpSolver = Callable[[np.ndarray, np.ndarray, np.ndarray], "tuple[np.ndarray | None, str]"]

CVXOPT_OPTIONS = {"show_progress": False, "abstol": 1e-9, "reltol": 1e-9, "feastol": 1e-9, "maxiters": 100}
"""Passed with every call, never set globally: the Robotarium's ``rps`` sets cvxopt's global options on import
(reltol and feastol 1e-2, maxiters 50), and a package must neither inherit nor change them."""


def solve_cvxopt(desired: np.ndarray, A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray | None, str]:
    """min ||u - desired||^2 s.t. A u <= b with cvxopt's interior-point QP, at CVXOPT_OPTIONS."""
    from cvxopt import matrix, solvers

    size = len(desired)
    try:
        result = solvers.qp(matrix(2.0 * np.eye(size)), matrix(-2.0 * desired), matrix(A), matrix(b),
                            options=dict(CVXOPT_OPTIONS))
    except (ValueError, ArithmeticError) as error:
        return None, f"cvxopt: {error}"
    if result["status"] != "optimal":
        return None, f"cvxopt: {result['status']}"
    return np.array(result["x"]).ravel(), "optimal"




def filter_commands(poses: np.ndarray, commands: np.ndarray, settings: BarrierSettings = BarrierSettings(),
                    solve: QpSolver = solve_cvxopt) -> FilterResult:
    """The safe unicycle commands closest to ``commands`` (n, 2) for robots at ``poses`` (n, 3)."""
    poses, commands = np.asarray(poses, float), np.asarray(commands, float)
    A, b, _ = constraints(poses, settings)
    desired = point_velocities(poses, commands, settings.projection_m).ravel()
    velocities, status = solve(desired, A, b)
    if velocities is None:
        return FilterResult(np.zeros_like(commands), ok=False, status=status)
    safe = _to_unicycle(poses, velocities.reshape(-1, 2), settings.projection_m)
    return FilterResult(scale_to_wheel_limit(safe), ok=True, status=status)


# ----- one robot's share (decentralised: what each agent of the co-simulation runs) ----------------------


def robot_constraints(poses: np.ndarray, robot: int, settings: BarrierSettings = BarrierSettings()) -> tuple[np.ndarray, np.ndarray]:
    """(A (m, 2), b (m,)): the rows of robot ``robot``'s point velocity u_i alone, every other robot held still.

    Each pair's row takes half the responsibility, -2 (p_i - p_j)^T u_i <= gamma h_ij^3 / 2, so that two
    robots that both keep their rows keep the pair's row of the joint certificate whatever the other does
    (Wang, Ames and Egerstedt's decentralised certificate); a robot that does not move (failed, or not
    filtering) leaves its neighbour with half the room, which is still safe. Walls and speed as above.
    """
    poses = np.asarray(poses, float)
    d, gamma, ds = settings.projection_m, settings.gamma, settings.safety_distance_m
    points = projected_points(poses, d)
    gaps = points[robot] - np.delete(points, robot, axis=0)
    box_rows, box_bounds = _box_rows(points[robot:robot + 1], settings)
    return (np.vstack([-2 * gaps, box_rows]),
            np.concatenate([0.5 * gamma * ((gaps**2).sum(axis=1) - ds**2) ** 3, box_bounds]))


def project_onto_polygon(desired: np.ndarray, A: np.ndarray, b: np.ndarray, tolerance: float = 1e-9) -> np.ndarray | None:
    """argmin ||u - desired|| s.t. A u <= b in the plane, exactly; None when the polygon is empty.

    The optimum is ``desired`` itself, its projection onto one constraint line, or a vertex where two
    lines cross: every candidate is computed at once and the closest feasible one is returned.
    """
    desired = np.asarray(desired, float)
    norms = (A**2).sum(axis=1)
    usable = norms > 1e-18
    A, b, norms = A[usable], b[usable], norms[usable]
    candidates = [desired[None]]
    candidates.append(desired - ((A @ desired - b) / norms)[:, None] * A)  # onto each line
    first, second = np.triu_indices(len(A), k=1)
    determinant = A[first, 0] * A[second, 1] - A[first, 1] * A[second, 0]
    crossing = np.abs(determinant) > 1e-12
    first, second, determinant = first[crossing], second[crossing], determinant[crossing]
    vertices = np.column_stack([b[first] * A[second, 1] - b[second] * A[first, 1],
                                A[first, 0] * b[second] - A[second, 0] * b[first]]) / determinant[:, None]
    candidates.append(vertices)
    points = np.concatenate(candidates)
    feasible = (points @ A.T - b <= tolerance * (1.0 + np.abs(b))).all(axis=1)
    if not feasible.any():
        return None
    points = points[feasible]
    return points[np.argmin(((points - desired) ** 2).sum(axis=1))]


def filter_robot_command(poses: np.ndarray, robot: int, command: np.ndarray,
                         settings: BarrierSettings = BarrierSettings()) -> FilterResult:
    """Robot ``robot``'s safe [v, w] closest to ``command`` (2,), knowing every robot's pose (n, 3).

    numpy only (a two-variable QP solved exactly by ``project_onto_polygon``); an empty polygon stops the
    robot and says so (``ok`` False), like the joint filter.
    """
    poses = np.asarray(poses, float)
    own = poses[robot:robot + 1]
    A, b = robot_constraints(poses, robot, settings)
    desired = point_velocities(own, np.asarray(command, float).reshape(1, 2), settings.projection_m)[0]
    velocity = project_onto_polygon(desired, A, b)
    if velocity is None:
        return FilterResult(np.zeros((1, 2)), ok=False, status="infeasible: no safe velocity")
    return FilterResult(scale_to_wheel_limit(_to_unicycle(own, velocity[None], settings.projection_m)), ok=True, status="optimal")


def filter_each_robot(poses: np.ndarray, commands: np.ndarray,
                      settings: BarrierSettings = BarrierSettings()) -> list[FilterResult]:
    """Every robot's ``filter_robot_command`` on the same poses: what a team of agents sends in one tick."""
    return [filter_robot_command(poses, i, commands[i], settings) for i in range(len(commands))]

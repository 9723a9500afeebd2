"""The Robotarium's GTernal robot and arena, as numbers (REFERENCE.md section 4), and the wheel mapping.

A differential-drive robot with wheel radius r and axle length L turns a unicycle command (v, w) into
wheel speeds  w_left = (v - w L / 2) / r,  w_right = (v + w L / 2) / r. A command that asks more
than MAX_WHEEL_RAD_S of a wheel is scaled as a whole, (v, w) -> s (v, w) with
s = MAX_WHEEL_RAD_S / max |wheel speed|, so the robot keeps the commanded arc (curvature w / v) and
only slows down; the Robotarium instead clips each wheel (which bends the arc) and counts an
actuator overrun, and so does our accounting (world/accounting.py).
"""

from __future__ import annotations

import numpy as np

CONTROL_PERIOD_S = 0.033
ROBOT_DIAMETER_M = 0.11
ROBOT_RADIUS_M = ROBOT_DIAMETER_M / 2
WHEEL_RADIUS_M = 0.016
AXLE_LENGTH_M = 0.11
MAX_WHEEL_RAD_S = 12.5
MAX_LINEAR_SPEED_M_S = 0.2
ARENA_HALF_EXTENT_M = (1.6, 1.0)
MAX_ROBOTS = 20
GOAL_REACHED_M = 0.075
"""On its goal: within this distance of it (the paper's Robotarium success radius and the authors' deployment script's)."""


def wheel_speeds(commands: np.ndarray) -> np.ndarray:
    """(n, 2) unicycle commands [v (m/s), w (rad/s)] -> (n, 2) wheel speeds [left, right] (rad/s).

    In the Robotarium's own arithmetic, (1 / (2 r)) (2 v -/+ l w), so that a limit checked here is the limit it
    checks, to the last bit."""
    commands = np.asarray(commands, dtype=float)
    v, w = commands[..., 0], commands[..., 1]
    r, l = WHEEL_RADIUS_M, AXLE_LENGTH_M
    return np.stack([(1 / (2 * r)) * (2 * v - l * w), (1 / (2 * r)) * (2 * v + l * w)], axis=-1)


def unicycle_from_wheels(wheels: np.ndarray) -> np.ndarray:
    """(n, 2) wheel speeds [left, right] (rad/s) -> (n, 2) [v, w]."""
    wheels = np.asarray(wheels, dtype=float)
    left, right = wheels[..., 0], wheels[..., 1]
    return np.stack([WHEEL_RADIUS_M * (left + right) / 2, WHEEL_RADIUS_M * (right - left) / AXLE_LENGTH_M], axis=-1)


WHEEL_LIMIT_MARGIN = 1e-6
"""Scaled commands aim this fraction below MAX_WHEEL_RAD_S: scaled to exactly 12.5 rad/s, a wheel can come out
of the Robotarium's arithmetic at 12.500000000000002 and count as an actuator overrun (REFERENCE.md 4b)."""


def scale_to_wheel_limit(commands: np.ndarray) -> np.ndarray:
    """Scale each (v, w) as a whole so that no wheel exceeds MAX_WHEEL_RAD_S (the arc is kept), with a margin of
    WHEEL_LIMIT_MARGIN."""
    commands = np.asarray(commands, dtype=float)
    peak = np.abs(wheel_speeds(commands)).max(axis=-1, keepdims=True)
    limit = MAX_WHEEL_RAD_S * (1 - WHEEL_LIMIT_MARGIN)
    return commands * np.where(peak > limit, limit / np.maximum(peak, 1e-12), 1.0)


def clip_wheels(commands: np.ndarray) -> np.ndarray:
    """The Robotarium's own limiting: each wheel clipped to MAX_WHEEL_RAD_S separately (bends the arc)."""
    return unicycle_from_wheels(np.clip(wheel_speeds(commands), -MAX_WHEEL_RAD_S, MAX_WHEEL_RAD_S))

"""The kinematic backend: exact unicycle integration at the control period, no physics.

With (v, w) held for dt the pose moves along the arc
    x += v/w (sin(theta + w dt) - sin(theta)),  y -= v/w (cos(theta + w dt) - cos(theta)),  theta += w dt
(straight when w = 0). Walls stop a robot: its centre is kept ROBOT_RADIUS_M inside the arena, as
the PyBullet walls do with the robot's body. Robots pass through each other (no contacts).
"""

from __future__ import annotations

import numpy as np

from world.backend import BackendStep, wrap_angle
from world.gternal import ARENA_HALF_EXTENT_M, CONTROL_PERIOD_S, ROBOT_RADIUS_M


def unicycle_arc(poses: np.ndarray, commands: np.ndarray, dt_s: float) -> np.ndarray:
    """(n, 3) poses after holding (n, 2) commands for dt_s, exactly."""
    x, y, theta = poses[:, 0], poses[:, 1], poses[:, 2]
    v, w = commands[:, 0], commands[:, 1]
    turning = np.abs(w) > 1e-9
    safe_w = np.where(turning, w, 1.0)
    theta_next = theta + w * dt_s
    dx = np.where(turning, v / safe_w * (np.sin(theta_next) - np.sin(theta)), v * dt_s * np.cos(theta))
    dy = np.where(turning, -v / safe_w * (np.cos(theta_next) - np.cos(theta)), v * dt_s * np.sin(theta))
    return np.stack([x + dx, y + dy, wrap_angle(theta_next)], axis=-1)


class KinematicWorld:
    def __init__(self, n_robots: int, control_period_s: float = CONTROL_PERIOD_S):
        self.n_robots, self.control_period_s = n_robots, control_period_s
        self.poses = np.zeros((n_robots, 3))
        self.velocities = np.zeros((n_robots, 2))

    def reset(self, poses: np.ndarray) -> BackendStep:
        self.poses = np.array(poses, dtype=float).reshape(self.n_robots, 3)
        self.velocities = np.zeros((self.n_robots, 2))
        return BackendStep(self.poses.copy(), self.velocities.copy())

    def step(self, commands: np.ndarray) -> BackendStep:
        commands = np.asarray(commands, dtype=float).reshape(self.n_robots, 2)
        moved = unicycle_arc(self.poses, commands, self.control_period_s)
        limit = np.array(ARENA_HALF_EXTENT_M) - ROBOT_RADIUS_M
        at_wall = (np.abs(moved[:, :2]) > limit).any(axis=-1)
        moved[:, :2] = np.clip(moved[:, :2], -limit, limit)
        self.poses = moved
        self.velocities = np.where(at_wall[:, None], [0.0, 1.0] * commands, commands)
        return BackendStep(self.poses.copy(), self.velocities.copy(), wall_contacts=int(at_wall.sum()))

    def close(self) -> None:
        pass

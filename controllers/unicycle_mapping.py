"""From the policy's double integrator to unicycle commands: what an agent sends its robot.

Numpy only (it ships inside Robotarium packages). Per policy step of ``dt_s`` (the trained step):

1. the policy's force u^i integrates the robot's planar velocity with the trained model
   (controllers/dynamics.py): v <- (1 - drag) v + dt u / m, then |v| <= max_speed;
2. the planar velocity drives a point ``projection_m`` ahead of the robot (a near-identity
   diffeomorphism): the unicycle command that moves that point with velocity v is
       v_lin = cos(theta) v_x + sin(theta) v_y,    w = (-sin(theta) v_x + cos(theta) v_y) / projection_m,
   with |w| capped at ``max_turn_rad_s``, then (v_lin, w) scaled as a whole so that no wheel exceeds
   12.5 rad/s (world/gternal.py: the arc is kept, the robot slows down).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from world.gternal import scale_to_wheel_limit

DEFAULT_PROJECTION_M = 0.05
DEFAULT_MAX_TURN_RAD_S = 3.6


@dataclass(frozen=True)
class PlanarModel:
    """The policy's robot model: mass (kg), drag per step, step (s), speed cap (m/s, None: none)."""

    mass_kg: float
    drag_per_step: float
    dt_s: float
    max_speed_m_s: float | None

    def integrate(self, velocity_m_s: np.ndarray, force_n: np.ndarray) -> np.ndarray:
        """(n, 2) velocities after one step with (n, 2) forces (VMAS's update, speed cap included)."""
        velocity = (1.0 - self.drag_per_step) * np.asarray(velocity_m_s, float) + self.dt_s * np.asarray(force_n, float) / self.mass_kg
        if self.max_speed_m_s is not None:
            speed = np.linalg.norm(velocity, axis=-1, keepdims=True)
            velocity = velocity * np.minimum(1.0, self.max_speed_m_s / np.maximum(speed, 1e-300))
        return velocity


def planar_to_unicycle(velocity_m_s: np.ndarray, poses: np.ndarray, projection_m: float = DEFAULT_PROJECTION_M,
                       max_turn_rad_s: float = DEFAULT_MAX_TURN_RAD_S) -> np.ndarray:
    """(n, 2) planar velocities and (n, 3) poses -> (n, 2) unicycle commands [v (m/s), w (rad/s)]."""
    velocity = np.asarray(velocity_m_s, float)
    theta = np.asarray(poses, float)[:, 2]
    cos, sin = np.cos(theta), np.sin(theta)
    linear = cos * velocity[:, 0] + sin * velocity[:, 1]
    angular = (-sin * velocity[:, 0] + cos * velocity[:, 1]) / projection_m
    return scale_to_wheel_limit(np.column_stack([linear, np.clip(angular, -max_turn_rad_s, max_turn_rad_s)]))


def projected_points(poses: np.ndarray, projection_m: float = DEFAULT_PROJECTION_M) -> np.ndarray:
    """(n, 3) poses -> (n, 2) the points the planar velocities drive."""
    poses = np.asarray(poses, float)
    return poses[:, :2] + projection_m * np.column_stack([np.cos(poses[:, 2]), np.sin(poses[:, 2])])

"""The pose controller the real simulator drives robots onto the testbed with (``create_pose_controller_hybrid``).

Two phases per robot. Approach: the position error, capped at ``velocity_magnitude_limit`` in length, as a
single-integrator velocity mapped to (v, w): v = gain x its component along the heading, w = the angle
between it and the heading scaled so that 90 degrees is ``angular_velocity_limit``. Once within
``position_error - position_epsilon``, rotate on the spot (w = 2 x heading error) until within
``rotation_error``; a robot pushed more than ``position_error`` away approaches again. Which phase each
robot is in persists between calls, and starts over whenever the team size of a call changes.
"""

from __future__ import annotations

import numpy as np


def si_to_unicycle_heading(dxi: np.ndarray, states: np.ndarray, linear_velocity_gain: float = 1.0,
                           angular_velocity_limit: float = np.pi) -> np.ndarray:
    """2 x N single-integrator velocities -> 2 x N [v; w] by projection on the heading (approach phase)."""
    heading = states[2]
    along = np.cos(heading) * dxi[0] + np.sin(heading) * dxi[1]
    across = -np.sin(heading) * dxi[0] + np.cos(heading) * dxi[1]
    return np.vstack([linear_velocity_gain * along, angular_velocity_limit * np.arctan2(across, along) / (np.pi / 2)])


def create_pose_controller_hybrid(linear_velocity_gain: float = 0.8, angular_velocity_limit: float = np.pi,
                                  velocity_magnitude_limit: float = 0.15, position_error: float = 0.03,
                                  position_epsilon: float = 0.01, rotation_error: float = 0.05):
    """``controller(states 3 x N, poses 3 x N) -> 2 x N [v; w]`` (see the module docstring)."""
    approaching = {"flags": np.ones(0, dtype=bool)}

    def controller(states: np.ndarray, poses: np.ndarray) -> np.ndarray:
        n = states.shape[1]
        if approaching["flags"].shape[0] != n:
            approaching["flags"] = np.ones(n, dtype=bool)
        flags = approaching["flags"]
        dxu = np.zeros((2, n))
        for i in range(n):
            error = poses[:2, i] - states[:2, i]
            distance = float(np.linalg.norm(error))
            heading_error = float(np.angle(np.exp(1j * (poses[2, i] - states[2, i]))))
            if flags[i] and distance > position_error - position_epsilon:
                if distance > velocity_magnitude_limit:
                    error = velocity_magnitude_limit * error / distance
                dxu[:, i] = si_to_unicycle_heading(error.reshape(2, 1), states[:, i:i + 1], linear_velocity_gain,
                                                   angular_velocity_limit)[:, 0]
            elif abs(heading_error) > rotation_error:
                flags[i] = distance > position_error
                dxu[1, i] = 2 * heading_error
        return dxu

    return controller

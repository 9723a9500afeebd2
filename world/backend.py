"""What a world backend offers the world server: poses in, commands in, one control period at a time.

Both backends (kinematic and PyBullet) honour this, so the server and the bus contract do not
depend on PyBullet; a hardware driver honours the bus contract itself (world/contract.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass
class BackendStep:
    poses: np.ndarray  # (n, 3): x (m), y (m), theta (rad)
    velocities: np.ndarray  # (n, 2): v (m/s) along the heading, w (rad/s)
    robot_contacts: int = 0
    """Robot pairs in physical contact after the step."""
    wall_contacts: int = 0
    """Robots touching a wall after the step."""
    lost: np.ndarray | None = None
    """(n,) robots the backend no longer hears from (a real robot whose poses stopped): failed by the server."""


class WorldBackend(Protocol):
    n_robots: int
    control_period_s: float

    def reset(self, poses: np.ndarray) -> BackendStep: ...

    def step(self, commands: np.ndarray) -> BackendStep:
        """Hold the (n, 2) unicycle commands [v, w] (already within the wheel limit) for one control period."""
        ...

    def close(self) -> None: ...


def wrap_angle(theta: np.ndarray) -> np.ndarray:
    return (np.asarray(theta) + np.pi) % (2 * np.pi) - np.pi

"""Poses to start from and a check for having arrived (the real V2 ``rps.utilities.misc``'s behaviour).

Randomness comes from the global generators the real simulator draws from, Python's ``random`` for the
charger slots and numpy's global ``np.random`` for random poses; the stand-in seeds both
(``PHMARL_STANDIN_SEED``) so that a rehearsal repeats.
"""

from __future__ import annotations

import random

import numpy as np

CHARGER_COLUMNS = 11


def generate_initial_poses(N: int, width: float = 3.0, height: float = 1.0) -> np.ndarray:
    """3 x N charger slots, drawn without replacement: x on CHARGER_COLUMNS points across ``width``, y at
    -height/2 (facing +pi/2, into the arena) or +height/2 (facing -pi/2). More than 22 robots cannot start:
    ``random.sample`` raises ValueError."""
    slots = [(x, y, np.pi / 2 if y < 0 else -np.pi / 2)
             for x in np.linspace(-width / 2, width / 2, CHARGER_COLUMNS) for y in (-height / 2, height / 2)]
    return np.array(random.sample(slots, N), dtype=float).reshape(N, 3).T


def generate_random_poses(N: int, spacing: float = 0.5, width: float = 3.0, height: float = 1.8) -> np.ndarray:
    """3 x N poses uniform in a width x height rectangle about the origin, every pair at least ``spacing``
    apart (rejection sampling, 10000 candidates at most), headings uniform in [-pi, pi)."""
    assert isinstance(N, int) and N > 0, "N must be a positive integer."
    assert spacing > 0 and width > 0 and height > 0, "spacing, width and height must be positive."
    capacity = int(np.floor(width * height / spacing ** 2))
    assert N <= capacity, f"Cannot fit {N} poses with spacing {spacing:.2f} m into {width:.2f} x {height:.2f} m (at most {capacity})."
    points: list[np.ndarray] = []
    for _ in range(10000):
        if len(points) == N:
            break
        candidate = np.array([(np.random.rand() - 0.5) * width, (np.random.rand() - 0.5) * height])
        if not points or np.linalg.norm(np.array(points) - candidate, axis=1).min() >= spacing:
            points.append(candidate)
    assert len(points) == N, f"Could not place {N} poses {spacing:.2f} m apart; reduce N or the spacing."
    return np.vstack([np.array(points).T, np.random.rand(N) * 2 * np.pi - np.pi])


def create_at_pose(position_error: float = 0.05, rotation_error: float = 0.2):
    """``at_pose(states, poses) -> (all arrived, (N,) bool per robot)``: within ``position_error`` (m, inclusive)
    and ``rotation_error`` (rad, inclusive, wrapped) of the pose."""

    def at_pose(states: np.ndarray, poses: np.ndarray):
        assert states.shape[0] == 3 and poses.shape[0] == 3 and states.shape[1] == poses.shape[1], "states and poses: 3 x N each"
        near = np.linalg.norm(states[:2] - poses[:2], axis=0) <= position_error
        heading = np.abs(np.angle(np.exp(1j * (states[2] - poses[2])))) <= rotation_error
        arrived = near & heading
        return bool(arrived.all()), arrived

    return at_pose

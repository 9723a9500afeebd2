"""Per-tick accounting, the way the Robotarium counts (REFERENCE.md section 4), plus physics contacts.

- boundary violation: a robot centre outside the arena [-1.6, 1.6] x [-1, 1];
- too close: a pair whose centres, each shifted 0.025 m forward along its heading, are within 0.135 m (and, beside
  the Robotarium's count, the longest stretch of ticks one pair stays so: a jam);
- actuator overrun: a command asking a wheel for more than 12.5 rad/s;
- contacts: robot-robot and robot-wall contacts the physics reports (PyBullet; none for kinematics).

Counts are per robot-tick (boundary, actuator) and per pair-tick (too close, contacts), as the
Robotarium's closing report counts them; ``Accounting.as_dict`` is what the final report prints.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from world.gternal import ARENA_HALF_EXTENT_M, MAX_WHEEL_RAD_S, wheel_speeds

FORWARD_OFFSET_M = 0.025
TOO_CLOSE_M = 0.135


def outside_arena(poses: np.ndarray) -> np.ndarray:
    """(n, 3) poses -> (n,) bool: centre outside the arena."""
    hx, hy = ARENA_HALF_EXTENT_M
    return (np.abs(poses[:, 0]) > hx) | (np.abs(poses[:, 1]) > hy)


def too_close_matrix(poses: np.ndarray) -> np.ndarray:
    """(..., n, 3) poses -> (..., n, n) bool: pairs (i < j, the upper triangle) whose forward-shifted centres are
    within TOO_CLOSE_M."""
    ahead = poses[..., :2] + FORWARD_OFFSET_M * np.stack([np.cos(poses[..., 2]), np.sin(poses[..., 2])], axis=-1)
    distance = np.linalg.norm(ahead[..., :, None, :] - ahead[..., None, :, :], axis=-1)
    return np.triu(distance < TOO_CLOSE_M, k=1)


def too_close_pairs(poses: np.ndarray, alive: np.ndarray | None = None) -> list[tuple[int, int]]:
    """Pairs (i < j) whose forward-shifted centres are within TOO_CLOSE_M."""
    close = too_close_matrix(poses)
    if alive is not None:
        close &= alive[:, None] & alive[None, :]
    return [tuple(map(int, pair)) for pair in np.argwhere(close)]


def longest_too_close_ticks(poses: np.ndarray) -> int:
    """(T, n, 3) poses -> the most consecutive ticks one pair stayed too close (0 when none ever was): a jam, where
    the pair-tick count cannot tell one long knot from many brief passes."""
    close = too_close_matrix(poses).reshape(poses.shape[0], -1)
    stretch = np.zeros(close.shape[1], dtype=int)
    longest = 0
    for now in close:
        stretch = np.where(now, stretch + 1, 0)
        longest = max(longest, int(stretch.max(initial=0)))
    return longest


def min_separation_m(poses: np.ndarray) -> float | None:
    """The smallest distance between two robots' centres over (T, n, 3) poses; None for one robot."""
    n = poses.shape[1]
    if n < 2:
        return None
    first, second = np.triu_indices(n, k=1)
    return float(np.linalg.norm(poses[:, first, :2] - poses[:, second, :2], axis=-1).min())


def settled_steps(within: np.ndarray) -> np.ndarray:
    """within (T, ...) bool per step (a robot within its goal radius) -> (...) int: the first step from which it stays
    within to the end, -1 where it is not within at the end (it never settles: a censored time to goal)."""
    within = np.asarray(within, dtype=bool)
    steps = within.shape[0]
    outside_from_end = np.argmax(~within[::-1], axis=0)  # steps within at the end, before the last one outside
    all_within = within.all(axis=0)
    settled = np.where(all_within, 0, steps - outside_from_end)
    return np.where(within[-1], settled, -1)


def actuator_overruns(commands: np.ndarray) -> np.ndarray:
    """(n, 2) commands -> (n,) bool: a wheel asked for more than MAX_WHEEL_RAD_S, strictly and with no tolerance,
    as the Robotarium counts."""
    return (np.abs(wheel_speeds(commands)) > MAX_WHEEL_RAD_S).any(axis=-1)


@dataclass
class Accounting:
    n_robots: int
    boundary_violations: int = 0
    too_close: int = 0
    actuator_overruns: int = 0
    robot_contacts: int = 0
    wall_contacts: int = 0
    deadline_misses: int = 0
    per_robot_boundary: list[int] = field(default_factory=list)
    per_robot_deadline_misses: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.per_robot_boundary = self.per_robot_boundary or [0] * self.n_robots
        self.per_robot_deadline_misses = self.per_robot_deadline_misses or [0] * self.n_robots

    def count_tick(self, poses: np.ndarray, commands: np.ndarray, alive: np.ndarray,
                   robot_contacts: int = 0, wall_contacts: int = 0) -> dict:
        """Count one tick; returns this tick's counts."""
        outside = outside_arena(poses) & alive
        pairs = too_close_pairs(poses, alive)
        overruns = actuator_overruns(commands) & alive
        self.boundary_violations += int(outside.sum())
        for i in np.flatnonzero(outside):
            self.per_robot_boundary[i] += 1
        self.too_close += len(pairs)
        self.actuator_overruns += int(overruns.sum())
        self.robot_contacts += robot_contacts
        self.wall_contacts += wall_contacts
        return {"outside": np.flatnonzero(outside).tolist(), "too_close": pairs, "overruns": np.flatnonzero(overruns).tolist()}

    def count_deadline_miss(self, robot: int) -> None:
        self.deadline_misses += 1
        self.per_robot_deadline_misses[robot] += 1

    def as_dict(self) -> dict:
        return asdict(self)

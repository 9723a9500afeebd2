"""Who meets whom when two robots come too close: the too-close pair-ticks of a run, split by encounter.

The Robotarium's count (world/accounting.py: forward-shifted centres within 0.135 m, per pair and tick) says how
often robots come too close, not how. Each too-close pair-tick is put in the first of these classes that holds,
from the poses after each tick and the velocity over that tick (every robot counted, as ``longest_too_close_s``):

- ``at_goal``: one robot of the pair is within GOAL_REACHED_M (0.075 m) of its goal: a robot passing, or pushing, one
  that has arrived;
- ``head_on``: both move (above MOVING_M_S) in directions within 60 degrees of opposite;
- ``same_way``: both move in directions within 60 degrees of each other: robots travelling side by side or one
  behind the other;
- ``crossing``: both move, their directions between those;
- ``stalled``: one or both stand still away from their goals: a jam, or a robot waiting.

A learned policy that comes too close as often as a classical one may do it in other ways (passing robots that have
arrived, or driving in packs), and each asks for another remedy; the classes say which.
"""

from __future__ import annotations

import numpy as np

from world.accounting import too_close_matrix
from world.gternal import GOAL_REACHED_M

MOVING_M_S = 0.02
"""A robot moves when its centre's speed over the tick is above this (a tenth of the GTernal's 0.2 m/s)."""
HEAD_ON_COSINE = -0.5
"""Directions of travel whose cosine is below this are head-on (within 60 degrees of opposite)."""
SAME_WAY_COSINE = 0.5
"""Directions of travel whose cosine is above this are the same way (within 60 degrees)."""
ENCOUNTERS = ("at_goal", "head_on", "same_way", "crossing", "stalled")
"""The classes, in the order they are tried."""
ENCOUNTER_KEYS = tuple(f"too_close_{name}" for name in ENCOUNTERS)
"""The team metrics' keys of the classes, in ``ENCOUNTERS``' order: ``too_close_<class>``."""


def too_close_encounters(poses: np.ndarray, goals: np.ndarray, control_period_s: float) -> dict[str, int]:
    """poses (T + 1, n, 3) from the start, goals (n, 2) -> too-close pair-ticks per class (``ENCOUNTER_KEYS``), over
    the poses after each of the T ticks."""
    poses = np.asarray(poses, dtype=float)
    after = poses[1:]
    tick, first, second = np.nonzero(too_close_matrix(after))
    velocity = np.diff(poses[:, :, :2], axis=0) / control_period_s
    arrived = np.linalg.norm(after[:, :, :2] - np.asarray(goals, dtype=float)[None], axis=-1) < GOAL_REACHED_M
    v_first, v_second = velocity[tick, first], velocity[tick, second]
    speed_first, speed_second = np.linalg.norm(v_first, axis=-1), np.linalg.norm(v_second, axis=-1)
    cosine = (v_first * v_second).sum(axis=-1) / np.maximum(speed_first * speed_second, 1e-12)
    at_goal = arrived[tick, first] | arrived[tick, second]
    moving = (speed_first > MOVING_M_S) & (speed_second > MOVING_M_S) & ~at_goal
    head_on = moving & (cosine < HEAD_ON_COSINE)
    same_way = moving & (cosine > SAME_WAY_COSINE)
    crossing = moving & ~head_on & ~same_way
    stalled = ~at_goal & ~moving
    counts = (at_goal, head_on, same_way, crossing, stalled)
    return {key: int(np.count_nonzero(mask)) for key, mask in zip(ENCOUNTER_KEYS, counts)}

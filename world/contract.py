"""The world contract: what a world (PyBullet, kinematic, or a driver for real robots) must do on the bus.

This is the hardware-in-the-loop interface. A driver for real robots (or a motion-capture feed plus
radios) stands in for our world by honouring exactly this, with the codec of bus/codec.py and the
keys of bus/keys.py:

Ticks (world -> everyone), key ``phmarl/<run>/world/tick``, codec TICK:
    tick index t (0, 1, ...), time t x control period (s), and for every robot i: pose (x, y, theta)
    in m and rad in the arena frame (origin at the centre, x along the 3.2 m side), velocity (v, w)
    in m/s and rad/s, goal (x, y) in m, and alive (its process is up and it has not failed).

Commands (robot i -> world), key ``phmarl/<run>/robot/<i>/cmd``, codec COMMAND:
    the tick t it answers, v (m/s) and w (rad/s) to hold from tick t to t + 1.

Deadlines and modes:
    lockstep (default): after publishing tick t the world waits until every live robot has sent
    its command for t, or ``command_deadline_s`` passes; a robot without a command keeps its
    previous one and a deadline miss is counted for it. Then the world steps one control period.
    real-time: the world publishes tick t every control period of the wall clock and steps with
    the commands that arrived before the next one; late commands are misses, as above.

Liveliness: each robot holds a Zenoh liveliness token ``phmarl/<run>/alive/robot/<i>``; the world
waits up to ``start_deadline_s`` for all tokens, and a robot whose token disappears is failed: it
is stopped (v = w = 0) and reported not alive from then on. The world holds
``phmarl/<run>/alive/world/0``.

Limits: a command is scaled as a whole so that no wheel exceeds 12.5 rad/s (world/gternal.py);
asking for more counts an actuator overrun. Accounting each tick (world/accounting.py) goes out on
``phmarl/<run>/world/report`` (codec REPORT) with the tick's counts, and a final report with the
totals when the run ends (``"final": true``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from configuration import ConfigError, bounds, choices
from world.gternal import ARENA_HALF_EXTENT_M, CONTROL_PERIOD_S


@dataclass(frozen=True)
class WorldConfig:
    run: str = "phmarl"
    n_robots: int = field(default=8, metadata=bounds(1, 50))
    backend: str = field(default="pybullet", metadata=choices("pybullet", "kinematic", "external"))
    """``external``: the run starts no world; a driver of real robots (world/ros2_driver.py) joins the bus as the
    world and honours this contract; the run's owner waits for it (``[bus] join_timeout_s``)."""
    mode: str = field(default="lockstep", metadata=choices("lockstep", "realtime"))
    ticks: int = field(default=900, metadata=bounds(1, 10_000_000))
    seed: int = field(default=0, metadata=bounds(0, 2**31 - 1))
    control_period_s: float = field(default=CONTROL_PERIOD_S, metadata=bounds(1e-4, 10.0))
    command_deadline_s: float = field(default=1.0, metadata=bounds(1e-4, 600.0))
    start_deadline_s: float = field(default=60.0, metadata=bounds(0.0, 3600.0))
    start_separation_m: float = field(default=0.4, metadata=bounds(0.0, 2.0))
    goal_separation_m: float = field(default=0.25, metadata=bounds(0.0, 2.0))
    placement_half_extent_m: tuple[float, ...] = field(default=(1.4, 0.7), metadata=bounds(0.0, 1.6))
    starts: tuple[float, ...] = ()
    """Explicit start poses, x0, y0, theta0, x1, ... (3 n values); empty: drawn from the seed."""
    goals: tuple[float, ...] = ()
    """Explicit goals, x0, y0, x1, ... (2 n values); empty: drawn from the seed."""
    gui: bool = False

    def validate(self) -> None:
        if self.starts and len(self.starts) != 3 * self.n_robots:
            raise ConfigError(f"starts: needs 3 x n_robots = {3 * self.n_robots} values, got {len(self.starts)}")
        if self.goals and len(self.goals) != 2 * self.n_robots:
            raise ConfigError(f"goals: needs 2 x n_robots = {2 * self.n_robots} values, got {len(self.goals)}")
        if len(self.placement_half_extent_m) != 2:
            raise ConfigError("placement_half_extent_m: needs two values (x, y)")
        hx, hy = ARENA_HALF_EXTENT_M
        for name, values, width in (("starts", self.starts, 3), ("goals", self.goals, 2)):
            points = np.reshape(values, (-1, width)) if values else np.zeros((0, width))
            if len(points) and ((np.abs(points[:, 0]) > hx) | (np.abs(points[:, 1]) > hy)).any():
                raise ConfigError(f"{name}: every point must lie in the arena [-{hx}, {hx}] x [-{hy}, {hy}] m")


def separated_points(rng: np.random.Generator, n: int, half_extent_m: tuple[float, float], separation_m: float,
                     tries: int = 10_000) -> np.ndarray:
    """n points uniform in the box, pairwise at least ``separation_m`` apart (rejection, robot by robot)."""
    points: list[np.ndarray] = []
    for _ in range(n):
        for _ in range(tries):
            candidate = (rng.random(2) * 2 - 1) * np.asarray(half_extent_m)
            if all(np.linalg.norm(candidate - p) >= separation_m for p in points):
                points.append(candidate)
                break
        else:
            raise ConfigError(f"n_robots: cannot place {n} robots {separation_m} m apart in +/-{half_extent_m} m")
    return np.array(points).reshape(n, 2)


def initial_layout(config: WorldConfig) -> tuple[np.ndarray, np.ndarray]:
    """(starts (n, 3), goals (n, 2)): the configured ones, or drawn from the seed."""
    rng = np.random.default_rng(config.seed)
    n = config.n_robots
    if config.starts:
        starts = np.reshape(config.starts, (n, 3)).astype(float)
    else:
        positions = separated_points(rng, n, tuple(config.placement_half_extent_m), config.start_separation_m)
        starts = np.column_stack([positions, rng.uniform(-np.pi, np.pi, n)])
    if config.goals:
        goals = np.reshape(config.goals, (n, 2)).astype(float)
    else:
        goals = separated_points(rng, n, tuple(config.placement_half_extent_m), config.goal_separation_m)
    return starts, goals

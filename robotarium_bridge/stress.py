"""A hostile nominal controller for testing the barrier certificate under the stand-in Robotarium's checks.

Each robot is given a target it should never reach safely: either another robot (which it chases at
full speed, so robots are driven at each other) or a point 0.5 m beyond a wall (so it is driven at
the wall). Its nominal command is v = 0.2 m/s forward (the Robotarium's speed limit) and
w = 4 (heading error) rad/s clipped to +/-4 rad/s, which with v = 0.2 also asks for more than the
wheels can give. The filtered command goes through the stand-in's ``set_velocities``/``step``, whose
per-step counts (boundary, too-close pairs with the forward offset, actuator overruns) are the verdict.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from controllers.barrier_casadi import SOLVERS
from controllers.barrier_certificates import filter_commands, filter_each_robot
from robotarium_bridge.standin.rps.robotarium import Robotarium
from world.contract import separated_points

START_SEPARATION_M = 0.3
PLACEMENT_HALF_EXTENT_M = (1.4, 0.8)
WALL_OVERSHOOT_M = 0.5
HEADING_GAIN_PER_S = 4.0
MAX_TURN_RAD_S = 4.0
NOMINAL_SPEED_M_S = 0.2


@dataclass
class HostileRun:
    seed: int
    n_robots: int
    ticks: int
    robots_too_close: int
    robots_outside_boundaries: int
    exceeded_actuator_limits: int
    infeasible_calls: int
    """Filter calls whose QP had no solution (every robot was then stopped, as documented)."""
    min_point_gap_m: float
    """Smallest centre-to-centre distance between two robots, each shifted 0.025 m forward, over the run."""
    filter_seconds: list[float] = field(default_factory=list, repr=False)


def hostile_targets(rng: np.random.Generator, n: int) -> np.ndarray:
    """Per robot: the index of the robot it chases (>= 0), or -1 - k for wall k (right, left, top, bottom)."""
    targets = np.empty(n, dtype=int)
    for i in range(n):
        if n > 1 and rng.random() < 0.5:
            targets[i] = rng.choice([j for j in range(n) if j != i])
        else:
            targets[i] = -1 - int(rng.integers(4))
    return targets


def hostile_commands(poses: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """(n, 2) unicycle commands [v, w] that drive each robot (poses (n, 3)) at its target."""
    aims = np.empty((len(poses), 2))
    half_x, half_y = 1.6 + WALL_OVERSHOOT_M, 1.0 + WALL_OVERSHOOT_M
    for i, target in enumerate(targets):
        if target >= 0:
            aims[i] = poses[target, :2]
        else:
            wall = -1 - target
            aims[i] = {0: (half_x, poses[i, 1]), 1: (-half_x, poses[i, 1]),
                       2: (poses[i, 0], half_y), 3: (poses[i, 0], -half_y)}[wall]
    bearing = np.arctan2(aims[:, 1] - poses[:, 1], aims[:, 0] - poses[:, 0])
    error = np.angle(np.exp(1j * (bearing - poses[:, 2])))
    return np.column_stack([np.full(len(poses), NOMINAL_SPEED_M_S),
                            np.clip(HEADING_GAIN_PER_S * error, -MAX_TURN_RAD_S, MAX_TURN_RAD_S)])


def hostile_run(seed: int, n_robots: int, ticks: int, solver: str = "cvxopt", filtered: bool = True,
                decentralised: bool = False) -> HostileRun:
    """Drive a random team with the hostile controller through the barrier filter in the stand-in simulator.

    ``filtered=False`` sends the nominal commands unfiltered: what the filter is up against.
    ``decentralised=True`` lets every robot filter its own command (``filter_robot_command``), as the
    co-simulation's agents do, instead of one joint QP.
    """
    rng = np.random.default_rng(seed)
    positions = separated_points(rng, n_robots, PLACEMENT_HALF_EXTENT_M, START_SEPARATION_M)
    start = np.column_stack([positions, rng.uniform(-np.pi, np.pi, n_robots)])
    targets = hostile_targets(rng, n_robots)
    robotarium = Robotarium(number_of_robots=n_robots, show_figure=False, initial_conditions=start.T, sim_in_real_time=False,
                            skip_initialization=True)  # the filter under test, not the drive onto the testbed
    infeasible, min_gap, seconds = 0, np.inf, []
    for _ in range(ticks):
        poses = robotarium.get_poses().T
        ahead = poses[:, :2] + 0.025 * np.column_stack([np.cos(poses[:, 2]), np.sin(poses[:, 2])])
        if n_robots > 1:
            gaps = np.linalg.norm(ahead[:, None] - ahead[None], axis=-1)[np.triu_indices(n_robots, k=1)]
            min_gap = min(min_gap, float(gaps.min()))
        started = time.perf_counter()
        commands = hostile_commands(poses, targets)
        if filtered and decentralised:
            results = filter_each_robot(poses, commands)
            seconds.append(time.perf_counter() - started)
            infeasible += sum(not result.ok for result in results)
            commands = np.concatenate([result.commands for result in results])
        elif filtered:
            result = filter_commands(poses, commands, solve=SOLVERS[solver])
            seconds.append(time.perf_counter() - started)
            infeasible += not result.ok
            commands = result.commands
        robotarium.set_velocities(np.arange(n_robots), commands.T)
        robotarium.step()
    verdict = robotarium.verdict()
    return HostileRun(seed=seed, n_robots=n_robots, ticks=ticks, robots_too_close=verdict["robots_too_close"],
                      robots_outside_boundaries=verdict["robots_outside_boundaries"],
                      exceeded_actuator_limits=verdict["exceeded_actuator_limits"], infeasible_calls=infeasible,
                      min_point_gap_m=min_gap, filter_seconds=seconds)

"""The reference team: every robot in one process, in the kinematic world, the reference a co-simulation must match.

Same world (world/kinematic.py), control period and per-robot step (controllers/robot_runtime.py)
as the agents, with nothing between the robots but their LinkReceivers: no bus, no processes, no
world backend or accounting. Two ways to act:

- ``simulate_team(runtime, ...)``: each robot's three rounds on the numpy runtime, each message
  through the impairment profile (the reference of the delay and loss semantics);
- ``simulate_team_batched(actor, ...)``: the batched torch policy acting for every robot at once on
  the r_comm disc graph (perfect communication), an implementation the agents do not share.
"""

from __future__ import annotations

import numpy as np
import torch

from agents.fast_run import team_links
from bus.impairment.receiver import LinkReceiver
from controllers.actor import SquashedGaussianActor
from controllers.numpy_runtime import PolicyRuntime
from controllers.robot_runtime import CONTROL_PERIOD_S, TeamRuntime
from controllers.rollout import adjacency_within
from world.kinematic import KinematicWorld


def _drive(team: TeamRuntime, starts: np.ndarray, goals: np.ndarray, ticks: int, control_period_s: float,
           team_force=None) -> np.ndarray:
    world = KinematicWorld(len(starts), control_period_s)
    poses = [world.reset(starts).poses]
    for tick in range(ticks):
        poses.append(world.step(team.tick(tick, poses[-1], goals, team_force=team_force)).poses)
    return np.array(poses)


def simulate_team(runtime: PolicyRuntime, starts: np.ndarray, goals: np.ndarray, ticks: int, r_comm_m: float,
                  profile: str = "perfect", seed: int = 0, control_period_s: float = CONTROL_PERIOD_S,
                  ) -> tuple[np.ndarray, list[LinkReceiver]]:
    """((ticks + 1, n, 3) poses, every robot's LinkReceiver) of the team on the numpy runtime through ``profile``."""
    links = team_links(profile, seed, r_comm_m, len(starts), deadline_ms=None, keep_decisions=True)
    team = TeamRuntime(runtime, links, control_period_s=control_period_s, r_comm_m=r_comm_m)
    return _drive(team, starts, goals, ticks, control_period_s), links


def simulate_team_batched(actor: SquashedGaussianActor, starts: np.ndarray, goals: np.ndarray, ticks: int,
                          r_comm_m: float, runtime: PolicyRuntime, control_period_s: float = CONTROL_PERIOD_S) -> np.ndarray:
    """(ticks + 1, n, 3) poses of the team driven by the batched ``actor`` (float64 recommended), perfect messages.

    ``runtime`` is the same policy's numpy runtime: it supplies the robot model and the step, not the actions."""
    dtype = next(actor.parameters(), torch.empty(0, dtype=torch.float64)).dtype  # float64 for a classical baseline
    team = TeamRuntime(runtime, team_links("perfect", 0, r_comm_m, len(starts), deadline_ms=None),
                       control_period_s=control_period_s, r_comm_m=r_comm_m)

    def batched_force(states: np.ndarray) -> np.ndarray:
        adjacency = adjacency_within(states[:, :2], r_comm_m)
        with torch.no_grad():
            return actor(torch.as_tensor(states[None], dtype=dtype), torch.as_tensor(adjacency[None]),
                         deterministic=True).action[0].numpy()

    return _drive(team, starts, goals, ticks, control_period_s, team_force=batched_force)

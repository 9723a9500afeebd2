"""The team in one process, with the co-simulation's dynamics: the reference the multi-process run must match.

Same world (world/kinematic.py), same control period, same policy period, same integration and
unicycle mapping (robotarium_bridge/unicycle_mapping.py) as the agents, but the batched torch policy
acts for every robot at once on the r_comm disc graph (perfect communication).
"""

from __future__ import annotations

import numpy as np
import torch

from agents.agent import policy_period_ticks
from controllers.actor import SquashedGaussianActor
from controllers.rollout import adjacency_within
from robotarium_bridge.unicycle_mapping import DEFAULT_PROJECTION_M, PlanarModel, planar_to_unicycle
from world.gternal import CONTROL_PERIOD_S
from world.kinematic import KinematicWorld


def simulate_team(actor: SquashedGaussianActor, starts: np.ndarray, goals: np.ndarray, ticks: int, r_comm_m: float,
                  control_period_s: float = CONTROL_PERIOD_S, projection_m: float = DEFAULT_PROJECTION_M) -> np.ndarray:
    """(ticks + 1, n, 3) poses of the team driven by ``actor`` (float64 recommended) from ``starts``."""
    a = actor.architecture
    model = PlanarModel(a.mass_kg, a.drag_per_step, a.dt_s, a.max_speed_m_s)
    period = policy_period_ticks(a.dt_s, control_period_s)
    n = len(starts)
    world = KinematicWorld(n, control_period_s)
    poses = [world.reset(starts).poses]
    velocity, command = np.zeros((n, 2)), np.zeros((n, 2))
    dtype = next(actor.parameters()).dtype
    for tick in range(ticks):
        if tick % period == 0:
            q = poses[-1][:, :2]
            states = np.concatenate([q, a.mass_kg * velocity, goals, np.zeros((n, a.n_extra))], axis=1)
            adjacency = adjacency_within(q, r_comm_m)
            with torch.no_grad():
                force = actor(torch.as_tensor(states[None], dtype=dtype), torch.as_tensor(adjacency[None]),
                              deterministic=True).action[0].numpy()
            velocity = model.integrate(velocity, force)
            command = planar_to_unicycle(velocity, poses[-1], projection_m)
        poses.append(world.step(command).poses)
    return np.array(poses)

"""Reverse transport (paper Sec. VI-A): robots inside a hollow box push it onto a goal.

VMAS's ``reverse_transport`` scenario with the paper's box mass 1 (``package_mass``; VMAS's default is
50): a 0.6 x 0.6 m hollow box spawns uniformly in [-1, 1]^2 with the robots (radius 0.03 m, force
0.5 u) inside, and a goal disc of radius 0.09 m elsewhere in [-1, 1]^2. VMAS 1.5.2 steps it with 5
substeps and collision force 500.

Robot i's state: g^i is the box's goal and the context is c^i = [box - q^i, v_box] (n_extra = 4), so
every token carries where the box is and how it moves, relative to the robot.

Reward of every robot per step (shared, the paper's "shared r"): 100 x the decrease of the box-goal
distance while the box is off the goal (VMAS's shaping) plus ON_GOAL_REWARD on the step the box
reaches the goal, which ends the episode (a terminal state).
"""

from __future__ import annotations

import torch
from vmas.scenarios.reverse_transport import Scenario as VmasReverseTransport

from world.scenarios.team_scenario import RobotModel, TeamScenario

BOX_MASS_KG = 1.0
ON_GOAL_REWARD = 10.0
SHAPING_FACTOR = 100.0


class ReverseTransport(TeamScenario, VmasReverseTransport):
    robot_model = RobotModel(dt_s=0.1, drag_per_step=0.25, mass_kg=1.0, max_speed_m_s=None, u_range_n=1.0)
    r_comm_m = 0.45
    n_extra = 4
    episode_steps = 400

    def make_world(self, batch_dim: int, device: torch.device, **kwargs):
        kwargs.setdefault("package_mass", BOX_MASS_KG)
        return super().make_world(batch_dim, device, **kwargs)

    def reset_world_at(self, env_index: int | None = None) -> None:
        super().reset_world_at(env_index)
        distance = self.box_goal_distance_m()
        if env_index is None:
            self.previous_distance_m = distance
        else:
            self.previous_distance_m[env_index] = distance[env_index]

    def box_goal_distance_m(self) -> torch.Tensor:
        return torch.linalg.vector_norm(self.package.state.pos - self.package.goal.state.pos, dim=-1)

    def box_on_goal(self) -> torch.Tensor:
        return self.world.is_overlapping(self.package, self.package.goal)

    def team_state(self) -> torch.Tensor:
        n = len(self.world.agents)
        q = self.positions()
        box = self.package.state.pos[:, None].expand(-1, n, -1)
        goal = self.package.goal.state.pos[:, None].expand(-1, n, -1)
        box_velocity = self.package.state.vel[:, None].expand(-1, n, -1)
        return torch.cat([q, self.velocities() * self.robot_model.mass_kg, goal, box - q, box_velocity], dim=-1)

    def team_reward(self) -> torch.Tensor:
        distance = self.box_goal_distance_m()
        on_goal = self.box_on_goal()
        shaping = SHAPING_FACTOR * (self.previous_distance_m - distance)
        reward = torch.where(on_goal, torch.full_like(distance, ON_GOAL_REWARD), shaping)
        self.previous_distance_m = distance
        return reward[:, None].expand(-1, len(self.world.agents)).clone()

    def done(self) -> torch.Tensor:
        return self.box_on_goal()

    def goal_distances_m(self) -> torch.Tensor:
        """Every robot's task distance is the box's distance to the goal."""
        return self.box_goal_distance_m()[:, None].expand(-1, len(self.world.agents))

    def reached_goal(self) -> torch.Tensor:
        return self.box_on_goal()[:, None].expand(-1, len(self.world.agents))

"""Grassland (DARL1N, REFERENCE.md section 3): robots forage while predators hunt them.

n learning robots (radius 0.05 m, max speed 1 m/s), n scripted predators (0.075 m, max speed 0.5 m/s:
the robots are twice as fast), n food respawning. A predator that overlaps an active robot catches
it. Reward of an active robot per step: minus the distance to the nearest food, +20 per food eaten,
-5 when caught (then it is deactivated). Predators (frozen, scripted) chase the nearest active
robot. Arena half-width 1.5, 2, 2.5, 3 m for 6, 12, 24, 48 bodies in all (robots and predators).
"""

from __future__ import annotations

import torch

from world.scenarios.foraging import ForagingScenario, arena_half_width_m, nearest, overlapping
from world.scenarios.team_scenario import RobotModel

HALF_WIDTH_M = {6: 1.5, 12: 2.0, 24: 2.5, 48: 3.0}
FOOD_REWARD, CAUGHT_PENALTY = 20.0, 5.0


class Grassland(ForagingScenario):
    robot_model = RobotModel(dt_s=0.1, drag_per_step=0.25, mass_kg=1.0, max_speed_m_s=1.0, u_range_n=1.0)
    n_extra = 3
    adversary_radius_m = 0.075
    adversary_max_speed_m_s = 0.5

    def adversary_count(self, n_robots: int) -> int:
        return n_robots

    def half_width_m(self, n_robots: int) -> float:
        return arena_half_width_m(2 * n_robots, HALF_WIDTH_M)

    def adversary_target(self) -> torch.Tensor:
        robots = self.positions()
        _, index = nearest(self.adversary_positions(), robots, self.active)
        return torch.gather(robots, 1, index[..., None].expand(-1, -1, 2))

    def team_reward(self) -> torch.Tensor:
        was_active = self.active.clone()
        distance, _ = self.nearest_food()
        eaten = self.eat_food()
        caught = overlapping(self.positions(), self.adversary_positions(),
                             self.robot_radius_m + self.adversary_radius_m).any(dim=-1) & was_active
        self.active = was_active & ~caught
        self.freeze_inactive()
        reward = -distance + FOOD_REWARD * eaten - CAUGHT_PENALTY * caught.to(distance.dtype)
        return reward * was_active.to(reward.dtype)

"""Adversarial (DARL1N, REFERENCE.md section 3): two equal teams compete for food and hunt in pairs.

n learning robots and n scripted adversaries (all radius 0.08 m, the same speed), n / 2 food items
(at least one) respawning. Reward of an active robot per step: +10 per food eaten, +5 when it takes
part in a 2-on-1 catch (it and at least one other active robot overlap an active adversary, which is
then deactivated), -5 when caught by two active adversaries (then it is deactivated). Adversaries
(frozen, scripted) head for their nearest food; they catch like the robots do. Arena half-width as
grassland's, by bodies in all.
"""

from __future__ import annotations

import torch

from world.scenarios.foraging import ForagingScenario, arena_half_width_m, nearest, overlapping
from world.scenarios.grassland import HALF_WIDTH_M

FOOD_REWARD, CATCH_REWARD, CAUGHT_PENALTY = 10.0, 5.0, 5.0
CATCHERS_NEEDED = 2


class Adversarial(ForagingScenario):
    n_extra = 3
    robot_radius_m = 0.08
    adversary_radius_m = 0.08

    def adversary_count(self, n_robots: int) -> int:
        return n_robots

    def food_count(self, n_robots: int) -> int:
        return max(1, n_robots // 2)

    def half_width_m(self, n_robots: int) -> float:
        return arena_half_width_m(2 * n_robots, HALF_WIDTH_M)

    def adversary_target(self) -> torch.Tensor:
        food = self.food_positions()
        _, index = nearest(self.adversary_positions(), food)
        return torch.gather(food, 1, index[..., None].expand(-1, -1, 2))

    def team_reward(self) -> torch.Tensor:
        robots_active, adversaries_active = self.active.clone(), self.adversary_active.clone()
        eaten = self.eat_food()
        contact = overlapping(self.positions(), self.adversary_positions(), self.robot_radius_m + self.adversary_radius_m)
        contact = contact & robots_active[:, :, None] & adversaries_active[:, None, :]  # (B, n robots, m adversaries)
        adversary_caught = contact.sum(dim=1) >= CATCHERS_NEEDED  # (B, m)
        robot_caught = contact.sum(dim=2) >= CATCHERS_NEEDED  # (B, n)
        catching = (contact & adversary_caught[:, None, :]).any(dim=-1)
        self.active = robots_active & ~robot_caught
        self.adversary_active = adversaries_active & ~adversary_caught
        self.freeze_inactive()
        reward = FOOD_REWARD * eaten + CATCH_REWARD * catching.to(eaten.dtype) - CAUGHT_PENALTY * robot_caught.to(eaten.dtype)
        return reward * robots_active.to(reward.dtype)

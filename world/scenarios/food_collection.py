"""Food collection (DARL1N, REFERENCE.md section 3): n robots (radius 0.05 m) and n food (0.03 m).

Reward of robot i per step: minus the distance to the nearest food, +1 per food it touches (which
then respawns, as the paper describes), -1 per other robot overlapping it. Arena half-width 1, 1.5,
2, 2.5 m for n = 3, 6, 12, 24 (constant density in between). No adversaries; r_comm 0.15 m.
"""

from __future__ import annotations

import torch

from world.scenarios.foraging import ForagingScenario, arena_half_width_m

HALF_WIDTH_M = {3: 1.0, 6: 1.5, 12: 2.0, 24: 2.5}


class FoodCollection(ForagingScenario):
    n_extra = 0

    def half_width_m(self, n_robots: int) -> float:
        return arena_half_width_m(n_robots, HALF_WIDTH_M)

    def team_reward(self) -> torch.Tensor:
        distance, _ = self.nearest_food()
        touched = self.eat_food()
        overlaps = self.overlapping_pairs().sum(dim=-1).to(distance.dtype)
        return -distance + touched - overlaps

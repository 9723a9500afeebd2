"""The paper's navigation: VMAS ``simple_spread`` with the per-agent reward of VMAS 1.2.6 and penalty 5.

n robots of radius 0.15 m and n landmarks spawn uniformly in [-1, 1]^2 (unbounded world, dt 0.1 s,
drag 0.25, mass 1 kg, |u| <= 1 N). Robot i is given landmark i as its goal g^i and observes only that
one (paper Sec. VI-A). The reward of robot i at each step is VMAS 1.2.6's per-agent form

    r^i = - sum_l min_j ||q^j - l||  -  5 * #{j != i : bodies of i and j overlap}

(the coverage term is the same for every robot; VMAS >= 1.2.13 shares one reward that counts each
overlap twice; 1.2.6 used a penalty of 1 where the paper uses 5). r_comm = 0.45 m, 400 steps.
"""

from __future__ import annotations

import torch

from world.scenarios.goal_team import GoalTeamScenario
from world.scenarios.team_scenario import RobotModel

COLLISION_PENALTY = 5.0


def coverage_reward(positions_m: torch.Tensor, landmarks_m: torch.Tensor) -> torch.Tensor:
    """(B,) minus the sum over landmarks of the distance to the closest robot."""
    distance = torch.cdist(landmarks_m, positions_m, compute_mode="donot_use_mm_for_euclid_dist")
    return -distance.min(dim=-1).values.sum(dim=-1)


class Navigation(GoalTeamScenario):
    robot_model = RobotModel(dt_s=0.1, drag_per_step=0.25, mass_kg=1.0, max_speed_m_s=None, u_range_n=1.0)
    robot_radius_m = 0.15
    r_comm_m = 0.45
    episode_steps = 400
    start_half_extent_m = (1.0, 1.0)
    goal_half_extent_m = (1.0, 1.0)

    def team_reward(self) -> torch.Tensor:
        coverage = coverage_reward(self.positions(), self.goals())
        overlaps = self.overlapping_pairs().sum(dim=-1).to(coverage.dtype)
        return coverage[:, None] - COLLISION_PENALTY * overlaps

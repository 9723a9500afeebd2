"""Navigation in the Robotarium's arena, with the dynamics the deployed agents run.

The arena is [-1.6, 1.6] x [-1, 1] m (walls: VMAS clamps robot centres to the arena shrunk by the
robot radius). Robots have radius 0.11 m (a safety disc around the GTernal's 0.11 m diameter),
r_comm = 0.75 m. Starts and goals are uniform in [-1.4, 1.4] x [-0.7, 0.7], goals at least 0.25 m
apart, starts at least 0.3 m apart. Robot i's reward is its own progress and safety:

    r^i = - ||q^i - g^i||  +  1 [ ||q^i - g^i|| < 0.075 m ]  -  5 * #{j != i : bodies of i and j overlap}

The bonus for being on the goal (the success criterion) is ours: with the distance alone, policies
settled 0.08-0.1 m short of their goals, a difference of 0.03 per step that the critic did not
resolve.

**Time step and speed limit: the mapping to the Robotarium.** The Robotarium's loop is 0.033 s and
its speed limit 0.2 m/s. The policy acts every POLICY_PERIOD_LOOPS = 3 iterations of that loop, so its
step is dt = 3 x 0.033 = 0.099 s: at each policy step the deployed agent integrates the policy's force
once (v <- (1 - drag) v + dt u / m, |v| <= v_max) and drives the robot with that velocity (mapped to
the unicycle) for the next 3 iterations, which moves it by dt v, exactly the training step. Mass 1
kg, drag per step 0.2475 = b dt / m with b = 2.5 N s/m, the continuous damping of VMAS's 0.25 at
0.1 s. The speed limit is the terminal speed of that damping: |u| <= 0.375 N gives
v = dt u / (m drag) <= 0.15 m/s, which leaves the unicycle mapping room to turn within the 12.5 rad/s
wheel limit (0.2 m/s per wheel); the hard cap v_max = 0.15 m/s is only a safety net. (A hard cap
with |u| <= 1 N was tried first: the policy then worked mostly against the cap, and after 40 minutes
of training robots still settled about 0.2 m from their goals.) An episode of 300 steps is 29.7 s, 900 Robotarium iterations: time for
the farthest start-goal pairs (3 m at 0.15 m/s is 20 s) with room to give way.
(Training at 0.033 s itself was tried first: three times the steps per episode, and SAC had not
learned the task after 7000 updates.)
"""

from __future__ import annotations

import torch

from world.gternal import ARENA_HALF_EXTENT_M, CONTROL_PERIOD_S
from world.scenarios.goal_team import GoalTeamScenario
from world.scenarios.team_scenario import RobotModel

ROBOTARIUM_DT_S = CONTROL_PERIOD_S
POLICY_PERIOD_LOOPS = 3
POLICY_DT_S = POLICY_PERIOD_LOOPS * ROBOTARIUM_DT_S
COLLISION_PENALTY = 5.0
ON_GOAL_BONUS = 1.0
MAX_SPEED_M_S = 0.15
MASS_KG = 1.0
DRAG_PER_STEP = 2.5 * POLICY_DT_S


class RobotariumNavigation(GoalTeamScenario):
    robot_model = RobotModel(dt_s=POLICY_DT_S, drag_per_step=DRAG_PER_STEP, mass_kg=MASS_KG, max_speed_m_s=MAX_SPEED_M_S,
                             u_range_n=MAX_SPEED_M_S * DRAG_PER_STEP * MASS_KG / POLICY_DT_S)  # terminal speed 0.15 m/s
    robot_radius_m = 0.11
    r_comm_m = 0.75
    episode_steps = 300
    start_half_extent_m = (1.4, 0.7)
    goal_half_extent_m = (1.4, 0.7)
    start_separation_m = 0.3
    goal_separation_m = 0.25
    world_semidims_m = (ARENA_HALF_EXTENT_M[0] - 0.11, ARENA_HALF_EXTENT_M[1] - 0.11)

    def team_reward(self) -> torch.Tensor:
        overlaps = self.overlapping_pairs().sum(dim=-1).to(torch.float32)
        distance = self.goal_distances_m()
        on_goal = (distance < self.on_goal_radius_m).to(distance.dtype)
        return -distance + ON_GOAL_BONUS * on_goal - COLLISION_PENALTY * overlaps

"""The VMAS evaluation's time to goal, counted as the co-simulation counts it (training/evaluation.py, agents/metrics.py),
and its overlaps of robots whose goals overlap."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from controllers.checkpoint import load_checkpoint
from controllers.classical_checkpoint import write_classical_checkpoint
from training.evaluation import evaluate
from training.team_env import TeamEnv
from tests.conftest import random_actor
from world.accounting import settled_steps


def test_a_robot_settles_at_the_first_step_from_which_it_stays_on_its_goal():
    within = np.array([[0, 1, 1, 0], [1, 1, 0, 0], [1, 1, 1, 0]], dtype=bool)  # steps x robots
    assert settled_steps(within).tolist() == [1, 0, 2, -1]


@pytest.mark.parametrize("episode_steps", [12, 200])
def test_robots_off_their_goal_at_the_end_are_censored_at_the_episodes_length(episode_steps):
    actor = load_checkpoint("checkpoints/pd_separation").actor
    result = evaluate(actor, "robotarium_navigation_team", 3, 4, seed=7, episode_steps=episode_steps)
    dt_s = 0.1  # robotarium_navigation_team's step
    assert result.time_to_goal_censored == pytest.approx(1.0 - result.success_rate)
    assert 0.0 < result.time_to_goal_mean_s <= episode_steps * dt_s
    if result.time_to_goal_censored == 1.0:
        assert result.time_to_goal_mean_s == pytest.approx(episode_steps * dt_s)


def test_a_short_episode_leaves_every_robot_censored_and_a_long_one_none():
    actor = load_checkpoint("checkpoints/pd_separation").actor
    short = evaluate(actor, "robotarium_navigation_team", 3, 4, seed=7, episode_steps=3)
    full = evaluate(actor, "robotarium_navigation_team", 3, 4, seed=7)
    assert short.time_to_goal_censored == 1.0 and short.time_to_goal_mean_s == pytest.approx(0.3)
    assert full.time_to_goal_censored == 0.0 and full.time_to_goal_mean_s < 10.0


def test_a_task_without_goals_has_no_time_to_goal():
    actor = random_actor(n_extra=21).to(torch.float32)  # sampling's context: 12 LiDAR rays and 9 cell values
    result = evaluate(actor, "sampling", 2, 2, seed=0, episode_steps=5)
    assert result.time_to_goal_mean_s is None and result.time_to_goal_censored is None
    assert result.overlap_pair_steps_goals_overlapping is None


def test_goals_nearer_than_two_radii_make_a_symmetric_pair_and_a_robot_none_with_itself():
    goals_m = torch.tensor([[[0.0, 0.0], [0.2, 0.0], [1.0, 0.0], [1.29, 0.0]]])
    env = TeamEnv("navigation", 4, 1, seed=0)  # robots of radius 0.15 m
    env.place(goals_m + torch.tensor([0.0, 0.5]), goals_m)
    pairs = env.scenario.goals_overlapping_pairs()
    expected = torch.zeros(1, 4, 4, dtype=torch.bool)
    expected[0, 0, 1] = expected[0, 1, 0] = expected[0, 2, 3] = expected[0, 3, 2] = True
    assert torch.equal(pairs, expected)


def test_a_team_settled_on_its_goals_goes_on_overlapping_where_its_goals_overlap(tmp_path):
    # PD to its own landmark settles on it within about 150 of navigation's 400 steps
    path = write_classical_checkpoint(tmp_path / "pd", "navigation", 0.25, time_scale=1.0, r_comm_m=None,
                                      deployable=False)
    result = evaluate(load_checkpoint(path).actor, "navigation", 4, 16, seed=3)
    assert 0.0 < result.overlap_pair_steps_goals_overlapping <= result.overlap_pair_steps
    settled = evaluate(load_checkpoint(path).actor, "navigation", 4, 16, seed=3, episode_steps=150)
    assert settled.overlap_pair_steps_goals_overlapping < result.overlap_pair_steps_goals_overlapping

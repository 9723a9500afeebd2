"""Reverse transport, sampling and the DARL1N scenarios: rewards and states on hand-computed cases (real VMAS)."""

from __future__ import annotations

import pytest
import torch
from vmas.scenarios.sampling import Scenario as VmasSampling

from training.team_env import TeamEnv


def at(entity, *xy: float) -> None:
    entity.set_pos(torch.tensor([xy], dtype=torch.float32), batch_index=None)
    if hasattr(entity.state, "vel") and entity.movable:
        entity.set_vel(torch.zeros(1, 2), batch_index=None)


def env_for(name: str, n: int, **options) -> TeamEnv:
    env = TeamEnv(name, n_robots=n, num_envs=1, seed=0, **options)
    env.reset()
    return env


# reverse transport ---------------------------------------------------------------------------------
def test_transport_state_carries_the_box_goal_and_the_box_relative_to_each_robot():
    env = env_for("reverse_transport", 2)
    s = env.scenario
    at(s.package, 0.5, 0.5)
    at(s.package.goal, -0.5, 0.0)
    at(s.team[0], 0.4, 0.6)
    at(s.team[1], 0.6, 0.4)
    s._team_state = None
    state = env.observe().states[0]
    assert state[0].tolist() == pytest.approx([0.4, 0.6, 0, 0, -0.5, 0.0, 0.1, -0.1, 0, 0], abs=1e-6)
    assert state[1, 6:8].tolist() == pytest.approx([-0.1, 0.1], abs=1e-6)


def test_transport_reward_is_100_times_the_box_progress_shared_by_every_robot():
    env = env_for("reverse_transport", 3)
    s = env.scenario
    at(s.package, 0.0, 0.0)
    at(s.package.goal, 1.0, 0.0)
    s.previous_distance_m = torch.tensor([1.2])
    assert s.team_reward()[0].tolist() == pytest.approx([20.0] * 3, abs=1e-4)


def test_transport_box_on_goal_pays_the_bonus_and_ends_the_episode():
    env = env_for("reverse_transport", 2)
    s = env.scenario
    at(s.package, 0.3, 0.3)
    at(s.package.goal, 0.3, 0.3)
    for robot in s.team:
        at(robot, 0.3, 0.3)
    step = env.step(torch.zeros(1, 2, 2))
    assert step.terminated.tolist() == [True] and step.truncated.tolist() == [False]
    assert step.rewards[0].tolist() == [10.0, 10.0]
    assert step.reached_goal[0].tolist() == [True, True]


# sampling -----------------------------------------------------------------------------------------
def test_sampling_normalisation_matches_vmas_cell_by_cell_loop():
    env = TeamEnv("sampling", n_robots=2, num_envs=3, seed=4)
    env.reset()
    ours = env.scenario.max_pdf.clone()
    VmasSampling.nomrlize_pdf(env.scenario)  # VMAS's own loop over the 1600 cells
    assert torch.allclose(ours, env.scenario.max_pdf, rtol=1e-5)


def test_sampling_pays_a_cell_once_and_shares_the_reward():
    env = env_for("sampling", 2)
    s = env.scenario
    at(s.team[0], 0.01, 0.01)
    at(s.team[1], 0.51, 0.51)
    value = s.sample(torch.tensor([[0.01, 0.01]]), norm=True) + s.sample(torch.tensor([[0.51, 0.51]]), norm=True)
    first = env.step(torch.zeros(1, 2, 2)).rewards[0]
    second = env.step(torch.zeros(1, 2, 2)).rewards[0]
    assert first.tolist() == pytest.approx([float(value)] * 2, rel=1e-5)
    assert second.tolist() == [0.0, 0.0]


def test_sampling_cell_values_are_vmas_samples_around_each_robot():
    env = TeamEnv("sampling", n_robots=3, num_envs=2, seed=6)
    env.reset()
    s = env.scenario
    env.step(torch.zeros(2, 3, 2))  # marks the robots' own cells as sampled
    values = s.cell_values()
    spacing = s.grid_spacing
    for k, (dx, dy) in enumerate(((1, 0), (-1, 0), (0, 1), (0, -1), (-1, -1), (1, -1), (-1, 1), (1, 1), (0, 0))):
        for i, robot in enumerate(s.team):
            expected = s.sample(robot.state.pos + torch.tensor([dx * spacing, dy * spacing]), norm=True)
            assert torch.allclose(values[:, i, k], expected, atol=1e-6)
    assert values[..., 8].abs().max() == 0.0  # own cells are sampled


def test_sampling_state_has_lidar_and_cell_values_as_context():
    env = env_for("sampling", 2)
    state = env.observe().states
    assert state.shape == (1, 2, 6 + 21)
    assert state[0, :, 4:6].abs().max() == 0.0  # g is the arena centre


# food collection ----------------------------------------------------------------------------------
def test_food_collection_reward_distance_food_and_overlaps():
    env = env_for("food_collection", 3)
    s = env.scenario
    at(s.team[0], 0.0, 0.0)
    at(s.team[1], 0.05, 0.0)  # overlaps robot 0 (radii 0.05)
    at(s.team[2], 0.8, 0.8)
    at(s.world.landmarks[0], 0.0, 0.5)
    at(s.world.landmarks[1], 0.8, 0.85)  # touched by robot 2 (0.05 < 0.08)
    at(s.world.landmarks[2], -0.9, -0.9)
    reward = s.team_reward()[0]
    assert reward.tolist() == pytest.approx([-0.5 - 1, -float(torch.tensor([0.05, 0.5]).norm()) - 1, -0.05 + 1], abs=1e-5)
    assert s.world.landmarks[1].state.pos[0].tolist() != pytest.approx([0.8, 0.85])  # eaten food respawned


def test_food_collection_goal_is_the_nearest_food():
    env = env_for("food_collection", 3)
    s = env.scenario
    at(s.team[0], 0.0, 0.0)
    for food, xy in zip(s.world.landmarks, ((1.0, 1.0), (0.2, -0.1), (-0.9, 0.0))):
        at(food, *xy)
    s._team_state = None
    assert env.observe().states[0, 0, 4:6].tolist() == pytest.approx([0.2, -0.1], abs=1e-6)


# grassland ----------------------------------------------------------------------------------------
def test_grassland_caught_robot_is_penalised_once_then_frozen():
    env = env_for("grassland", 2)
    s = env.scenario
    at(s.team[0], 0.0, 0.0)
    at(s.team[1], 1.0, 1.0)
    at(s.adversaries[0], 0.1, 0.0)  # within 0.05 + 0.075 of robot 0
    at(s.adversaries[1], -1.0, -1.0)
    for food, xy in zip(s.world.landmarks, ((0.0, 0.3), (1.0, 0.6))):
        at(food, *xy)
    reward = s.team_reward()[0]
    assert reward.tolist() == pytest.approx([-0.3 - 5.0, -0.4], abs=1e-5)
    assert s.active[0].tolist() == [False, True]
    step = env.step(torch.ones(1, 2, 2))
    assert step.rewards[0, 0] == 0.0
    assert step.states[0, 0, 0:4].tolist() == pytest.approx([0.0, 0.0, 0.0, 0.0], abs=1e-6)
    assert step.states[0, 0, 8] == 0.0  # its active flag in the context


def test_grassland_predators_chase_the_nearest_active_robot():
    env = env_for("grassland", 2)
    s = env.scenario
    at(s.team[0], 0.5, 0.0)
    at(s.team[1], -1.5, 0.0)
    at(s.adversaries[0], 0.0, 0.0)
    at(s.adversaries[1], -1.0, 0.0)
    assert s.adversary_target()[0].flatten().tolist() == pytest.approx([0.5, 0.0, -1.5, 0.0])
    s.active[0, 0] = False
    assert s.adversary_target()[0, 0].tolist() == pytest.approx([-1.5, 0.0])


# adversarial --------------------------------------------------------------------------------------
def test_adversarial_two_on_one_catches_and_pays_the_catchers():
    env = env_for("adversarial", 2)
    s = env.scenario
    at(s.team[0], 0.0, 0.0)
    at(s.team[1], 0.1, 0.0)
    at(s.adversaries[0], 0.05, 0.05)  # overlaps both robots (reach 0.16)
    at(s.adversaries[1], 1.5, 1.5)
    at(s.world.landmarks[0], -1.5, 1.5)
    assert s.team_reward()[0].tolist() == [5.0, 5.0]
    assert s.adversary_active[0].tolist() == [False, True]


def test_adversarial_robot_caught_by_two_adversaries_loses_five():
    env = env_for("adversarial", 2)
    s = env.scenario
    at(s.team[0], 0.0, 0.0)
    at(s.team[1], 1.5, -1.5)
    at(s.adversaries[0], 0.1, 0.0)
    at(s.adversaries[1], -0.1, 0.0)
    at(s.world.landmarks[0], -1.5, 1.5)
    assert s.team_reward()[0].tolist() == [-5.0, 0.0]
    assert s.active[0].tolist() == [False, True]

"""Training robots that move as deployed unicycles (training/unicycle_drive.py), held against the kinematic world."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import vmas

from controllers.robot_runtime import PlanarModel, drive_step
from training.team_env import TeamEnv
from world.kinematic import KinematicWorld
from world.scenarios import SCENARIOS
from world.scenarios.robotarium_navigation_native import DEPLOYED_TIME_SCALE

SCENARIO = "robotarium_navigation_team_unicycle"


def placed(scenario: str, starts: list, goals: list, num_envs: int = 1) -> TeamEnv:
    env = TeamEnv(scenario, n_robots=len(starts), num_envs=num_envs, seed=0)
    env.place(torch.tensor([starts] * num_envs, dtype=torch.float32), torch.tensor([goals] * num_envs, dtype=torch.float32))
    return env


def test_the_deployed_time_scale_spans_eight_robotarium_iterations_per_policy_step():
    assert DEPLOYED_TIME_SCALE == pytest.approx(2.64)
    assert placed(SCENARIO, [[0.0, 0.0]], [[1.0, 0.0]]).scenario.drive.ticks == 8


def test_a_unicycle_robot_moves_as_the_kinematic_world_moves_the_deployed_robot():
    env = placed(SCENARIO, [[0.3, -0.2], [-1.0, 0.5]], [[1.0, 0.0], [-1.2, -0.6]])
    drive = env.scenario.drive
    model = drive.model
    world = KinematicWorld(2)
    world.reset(drive.poses[0])
    velocity = np.zeros((2, 2))
    forces = np.random.default_rng(3).uniform(-1.0, 1.0, (25, 2, 2))
    for force in forces:
        step = env.step(torch.tensor(force[None], dtype=torch.float32))
        velocity, command = drive_step(model, velocity, force, world.poses, DEPLOYED_TIME_SCALE)
        for _ in range(8):
            world.step(command)
        assert step.states[0, :, 0:2].numpy() == pytest.approx(world.poses[:, :2], abs=2e-5)
        assert step.states[0, :, 2:4].numpy() == pytest.approx(model.mass_kg * velocity, abs=2e-5)


def test_a_unicycle_robot_cannot_move_sideways_where_a_double_integrator_does():
    sideways = {}
    for scenario in (SCENARIO, "robotarium_navigation_team"):
        env = placed(scenario, [[0.0, 0.0]], [[1.0, 1.0]])
        if env.scenario.drive is not None:
            env.scenario.drive.poses[0, 0, 2] = 0.0  # facing +x
        for _ in range(3):
            step = env.step(torch.tensor([[[0.0, 1.0]]]))  # pushed along +y
        sideways[scenario] = float(step.states[0, 0, 1])
    assert sideways["robotarium_navigation_team"] > 0.05
    assert abs(sideways[SCENARIO]) < 0.5 * sideways["robotarium_navigation_team"]


def test_a_unicycle_robot_observes_the_velocity_it_integrates_not_its_centre_s_motion():
    env = placed(SCENARIO, [[0.0, 0.0]], [[1.0, 1.0]])
    env.scenario.drive.poses[0, 0, 2] = np.pi / 2  # facing +y
    step = env.step(torch.tensor([[[1.0, 0.0]]]))  # pushed along +x
    model = env.scenario.drive.model
    expected = PlanarModel(model.mass_kg, model.drag_per_step, model.dt_s, model.max_speed_m_s).integrate(np.zeros((1, 2)), np.array([[1.0, 0.0]]))
    assert step.states[0, 0, 2:4].numpy() == pytest.approx(model.mass_kg * expected[0], abs=1e-6)
    assert abs(float(step.states[0, 0, 0])) < model.dt_s * expected[0, 0]


def test_every_environment_that_resets_draws_its_robots_new_headings_and_rests_them():
    env = placed(SCENARIO, [[0.0, 0.0], [0.5, 0.0]], [[1.0, 1.0], [-1.0, 0.0]], num_envs=3)
    drive = env.scenario.drive
    for _ in range(2):
        env.step(torch.full((3, 2, 2), 0.5))
    before = drive.poses.copy()
    env.env.reset_at(1)
    assert drive.poses[0] == pytest.approx(before[0]) and drive.poses[2] == pytest.approx(before[2])
    assert not np.allclose(drive.poses[1, :, 2], before[1, :, 2])
    assert np.all(drive.velocities_m_s[1] == 0.0) and np.any(drive.velocities_m_s[0] != 0.0)
    assert drive.poses[1, :, :2] == pytest.approx(env.scenario.positions()[1].numpy(), abs=1e-6)


def test_a_unicycle_scenario_refuses_to_step_without_its_drive():
    env = vmas.make_env(scenario=SCENARIOS[SCENARIO](), num_envs=1, device="cpu", continuous_actions=True, seed=0,
                        n_agents=2)
    with pytest.raises(RuntimeError, match="TeamEnv"):
        env.step([torch.zeros(1, 2), torch.zeros(1, 2)])


def test_two_unicycle_robots_that_meet_are_pushed_apart_by_the_scenario_s_contacts():
    env = placed("robotarium_navigation_team_crossing_unicycle", [[-0.15, 0.0], [0.15, 0.0]], [[1.0, 0.0], [-1.0, 0.0]])
    drive = env.scenario.drive
    drive.poses[0, :, 2] = [0.0, np.pi]  # facing each other
    closest = np.inf
    for _ in range(15):
        step = env.step(torch.tensor([[[1.0, 0.0], [-1.0, 0.0]]]))
        closest = min(closest, float(torch.linalg.vector_norm(step.states[0, 0, :2] - step.states[0, 1, :2])))
    assert closest > 0.15  # discs of 0.11 m: without contacts the centres would have passed through each other

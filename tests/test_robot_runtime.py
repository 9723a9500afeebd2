"""The one robot runtime: its period, its time scale, and one step equal to the pieces it is made of."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.checkpoint import save_checkpoint
from controllers.classical_checkpoint import write_classical_checkpoint
from controllers.numpy_runtime import PolicyRuntime
from controllers.robot_runtime import BROADCAST, RobotRuntime, TeamRuntime, policy_period_ticks
from controllers.three_rounds import team_rounds
from controllers.unicycle_mapping import planar_to_unicycle, projected_points
from tests.conftest import random_actor
from world.kinematic import KinematicWorld

NATIVE = {"dt_s": 0.1, "drag_per_step": 0.25, "max_speed_m_s": None}


def runtime_of(tmp_path, **architecture) -> PolicyRuntime:
    save_checkpoint(tmp_path / "policy", random_actor(seed=5, **architecture))
    return PolicyRuntime.load(tmp_path / "policy" / "weights.npz")


class Perfect:
    """A delivery that hands every offered payload over (no impairment, every link in range)."""

    def receive(self, tick, round_index, offered, positions_m):
        return {j: p for j, p in offered.items() if p is not None}


def test_a_policy_step_spans_its_time_scaled_dt_in_world_ticks(tmp_path):
    runtime = runtime_of(tmp_path, time_scale=2.64, **NATIVE)
    assert RobotRuntime(runtime, 0).period_ticks == 8 == policy_period_ticks(0.264)
    with pytest.raises(ValueError, match="whole number"):
        RobotRuntime(runtime_of(tmp_path, time_scale=2.5, **NATIVE), 0)


def test_a_time_scaled_robot_sends_its_policy_velocity_divided_by_the_time_scale(tmp_path):
    fast, slow = RobotRuntime(runtime_of(tmp_path, **NATIVE | {"dt_s": 0.099}), 0), \
        RobotRuntime(runtime_of(tmp_path, time_scale=2.0, **NATIVE | {"dt_s": 0.099}), 0)
    poses = np.array([[0.2, -0.1, 0.4], [0.5, 0.3, -1.0]])
    for robot in (fast, slow):
        robot.round1(poses, np.array([1.0, 0.5]))
        robot.actuate(np.array([0.8, 0.3]))
    np.testing.assert_allclose(fast.velocity_m_s, slow.velocity_m_s)  # the policy's own time: the same step
    np.testing.assert_allclose(slow.command, planar_to_unicycle(fast.velocity_m_s[None] / 2.0, poses[:1])[0])
    assert abs(slow.command[0]) < abs(fast.command[0])


def test_a_team_step_equals_the_three_rounds_integrated_and_mapped(tmp_path):
    runtime = runtime_of(tmp_path, dt_s=0.099, drag_per_step=0.2475, max_speed_m_s=0.15)
    rng = np.random.default_rng(2)
    poses = np.column_stack([rng.uniform(-0.5, 0.5, (5, 2)), rng.uniform(-np.pi, np.pi, 5)])
    goals = rng.uniform(-1, 1, (5, 2))
    team = TeamRuntime(runtime, [Perfect() for _ in range(5)])
    commands = team.tick(0, poses, goals)
    states = np.concatenate([poses[:, :2], np.zeros((5, 2)), goals], axis=1)
    expected = team_rounds(runtime, states, np.ones((5, 5), dtype=bool)).action
    velocity = team.robots[0].model.integrate(np.zeros((5, 2)), expected)
    np.testing.assert_allclose(commands, planar_to_unicycle(velocity, poses), atol=1e-12)
    assert team.tick(1, poses, goals) is not None and all(not r.due(1) for r in team.robots)


def test_round2_goes_only_to_the_neighbours_a_robot_heard(tmp_path):
    robot = RobotRuntime(runtime_of(tmp_path, dt_s=0.099, drag_per_step=0.2475, max_speed_m_s=0.15), 1)
    poses = np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [0.6, 0.0, 0.0]])
    state = robot.round1(poses, np.zeros(2))[BROADCAST]
    heard = {2: state + 0.1}
    assert set(robot.round2(heard)) == {2}


def test_a_robot_on_the_thinned_graph_answers_only_the_neighbours_no_nearer_robot_screens(tmp_path):
    runtime = runtime_of(tmp_path, interaction_graph="thinned", dt_s=0.099, drag_per_step=0.2475, max_speed_m_s=0.15)
    poses = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.15, 0.0, 0.0]])
    team = TeamRuntime(runtime, [Perfect() for _ in range(3)], r_comm_m=0.75)
    outgoing = [robot.round1(poses, np.zeros(2)) for robot in team.robots]
    heard = [{j: outgoing[j][BROADCAST] for j in range(3) if j != i} for i in range(3)]
    assert [set(robot.round2(got)) for robot, got in zip(team.robots, heard)] == [set(), {2}, {1}]
    with pytest.raises(ValueError, match="r_comm_m"):
        TeamRuntime(runtime, [Perfect() for _ in range(3)])


@pytest.mark.parametrize("certificate", ["joint", "shares"])
def test_a_team_behind_a_certificate_sends_filtered_commands_and_counts_its_interventions(tmp_path, certificate):
    from controllers.barrier_certificates import filter_commands, filter_each_robot

    runtime = runtime_of(tmp_path, dt_s=0.099, drag_per_step=0.2475, max_speed_m_s=0.15)
    poses = np.array([[-0.09, 0.0, 0.0], [0.09, 0.0, np.pi]])  # nose to nose
    goals = np.array([[1.0, 0.0], [-1.0, 0.0]])  # through each other
    team = TeamRuntime(runtime, [Perfect(), Perfect()], certificate=certificate)
    plain = TeamRuntime(runtime, [Perfect(), Perfect()])
    for _ in range(4):  # let the policy pick up speed
        commands, nominal = team.tick(0, poses, goals), plain.tick(0, poses, goals)
    expected = (filter_commands(poses, nominal).commands if certificate == "joint"
                else np.concatenate([r.commands for r in filter_each_robot(poses, nominal)]))
    np.testing.assert_allclose(commands, expected, atol=1e-6)
    assert all(robot.barrier.interventions > 0 for robot in team.robots)
    assert all(robot.barrier.interventions == 0 for robot in plain.robots)


def test_transfer_refuses_a_time_scale_that_is_not_a_whole_number_of_ticks(tmp_path):
    from controllers.transfer import write_transferred_checkpoint

    save_checkpoint(tmp_path / "source", random_actor(seed=1))
    with pytest.raises(ValueError, match="--time-scale"):
        write_transferred_checkpoint(tmp_path / "source", tmp_path / "bad", "robotarium_navigation_native", 1.0,
                                     time_scale=2.5)
    folder = write_transferred_checkpoint(tmp_path / "source", tmp_path / "good", "robotarium_navigation_native", 1.0,
                                          r_comm_m=0.75, time_scale=2.64)
    assert RobotRuntime(PolicyRuntime.load(folder / "weights.npz"), 0).period_ticks == 8


def test_a_robot_observing_its_driven_point_gives_the_policy_that_point_as_q(tmp_path):
    centre, point = (RobotRuntime(runtime_of(tmp_path, time_scale=2.64, observed_point_m=d, **NATIVE), 0) for d in (0.0, 0.05))
    poses = np.array([[0.2, -0.1, 0.4], [0.5, 0.3, -1.0]])
    q_centre, q_point = (robot.round1(poses, np.array([1.0, 0.5]))[BROADCAST][:2] for robot in (centre, point))
    np.testing.assert_allclose(q_centre, poses[0, :2])
    np.testing.assert_allclose(q_point, poses[0, :2] + 0.05 * np.array([np.cos(0.4), np.sin(0.4)]))


@pytest.mark.parametrize("observed", [0.02, 0.05])
def test_a_robot_observing_a_point_moves_that_point_with_the_policys_velocity(tmp_path, observed):
    """The unicycle command moves the observed point, lateral part included, with the planar velocity the policy
    integrated (in the world's time): the closed loop the policy was trained in, at any observed distance."""
    folder = write_classical_checkpoint(tmp_path / "pd", observed_point_m=observed)
    robot = RobotRuntime(PolicyRuntime.load(folder / "weights.npz"), 0)
    pose = np.array([[0.1, -0.2, 0.7]])
    robot.policy_step(pose, np.array([0.1, 0.4]), lambda round_index, outgoing: {})  # the goal off to one side
    linear, angular = robot.command
    heading = np.array([np.cos(0.7), np.sin(0.7)])
    point_velocity = linear * heading + angular * observed * np.array([-heading[1], heading[0]])
    wanted = robot.velocity_m_s / robot.policy.time_scale
    assert np.linalg.norm(wanted) > 1e-3 and abs(heading[0] * wanted[1] - heading[1] * wanted[0]) > 1e-4  # it must turn
    np.testing.assert_allclose(point_velocity, wanted, rtol=0, atol=1e-9)


def test_a_pd_robot_settles_on_its_goal_the_point_it_observes(tmp_path):
    """observed_point_m 0.05: the point its velocity drives ends on the goal; 0: the centre does, 0.05 m behind it;
    0.02: the robot drives the point it observes, 0.02 m ahead, onto the goal, its centre 0.02 m behind."""
    goal = np.array([[0.4, 0.3]])
    miss_m = {}
    for observed in (0.0, 0.02, 0.05):
        folder = write_classical_checkpoint(tmp_path / f"pd_{observed}", observed_point_m=observed)
        team = TeamRuntime(PolicyRuntime.load(folder / "weights.npz"), [Perfect()])
        world = KinematicWorld(1)
        poses = world.reset(np.array([[-0.5, -0.2, 2.5]])).poses
        for tick in range(1800):
            poses = world.step(team.tick(tick, poses, goal)).poses
        miss_m[observed] = [float(np.linalg.norm(projected_points(poses, d)[0] - goal[0])) for d in (0.0, 0.02, 0.05)]
    assert miss_m[0.05][2] < 1e-3 and abs(miss_m[0.05][0] - 0.05) < 1e-3
    assert miss_m[0.02][1] < 1e-3 and abs(miss_m[0.02][0] - 0.02) < 1e-3
    assert miss_m[0.0][0] < 1e-3 and abs(miss_m[0.0][2] - 0.05) < 1e-3

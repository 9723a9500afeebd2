"""PyBullet's differential-drive robots against the commands and against the exact unicycle."""

from __future__ import annotations

import numpy as np
import pytest

from world.accounting import outside_arena
from world.gternal import MAX_WHEEL_RAD_S, scale_to_wheel_limit, wheel_speeds
from world.kinematic import KinematicWorld
from world.pybullet_world import PyBulletWorld

ONE_SECOND_TICKS = round(1.0 / 0.033)  # 30 ticks = 0.99 s


@pytest.fixture
def one_robot():
    world = PyBulletWorld(1)
    yield world
    world.close()


def hold(world, command, ticks):
    for _ in range(ticks):
        step = world.step(np.array([command] * world.n_robots))
    return step


def test_straight_at_0_1_m_s_for_one_second_moves_0_1_m_and_keeps_heading(one_robot):
    one_robot.reset(np.array([[0.0, 0.0, 0.3]]))
    step = hold(one_robot, (0.1, 0.0), ONE_SECOND_TICKS + 1)
    travelled = np.hypot(*step.poses[0, :2])
    assert travelled == pytest.approx(0.1, abs=0.01)
    assert step.poses[0, 2] == pytest.approx(0.3, abs=0.01)


def test_a_robot_told_to_stand_still_stays_within_5_mm_for_30_s():
    """The wheels' motors hold against the chassis resting tilted on a caster (it crept 7.6 cm with 10 solver iterations)."""
    world = PyBulletWorld(3)
    start = world.reset(np.array([[0.0, 0.0, 0.7], [0.5, 0.5, -2.0], [-0.8, 0.1, 3.0]])).poses
    step = hold(world, (0.0, 0.0), 30 * ONE_SECOND_TICKS)
    world.close()
    assert np.linalg.norm(step.poses[:, :2] - start[:, :2], axis=1).max() < 0.005
    assert np.abs(step.poses[:, 2] - start[:, 2]).max() < 0.01


def test_turning_at_1_rad_s_for_one_second_turns_1_rad(one_robot):
    one_robot.reset(np.array([[0.0, 0.0, 0.0]]))
    step = hold(one_robot, (0.0, 1.0), ONE_SECOND_TICKS + 1)
    assert step.poses[0, 2] == pytest.approx(1.0, abs=0.1)
    assert np.hypot(*step.poses[0, :2]) < 0.005


def test_over_limit_command_is_scaled_keeping_the_arc():
    command = np.array([[0.3, 3.0]])
    scaled = scale_to_wheel_limit(command)
    assert MAX_WHEEL_RAD_S * (1 - 1e-5) <= np.abs(wheel_speeds(scaled)).max() <= MAX_WHEEL_RAD_S
    assert scaled[0, 1] / scaled[0, 0] == pytest.approx(10.0)


def robotarium_wheel_speeds(dxu: np.ndarray) -> np.ndarray:
    """The real V2 simulator's check, as its source writes it (REFERENCE.md 4b): 2 x N [v; w] -> 2 x N wheels."""
    r, l = 0.016, 0.11
    return np.vstack([(1 / (2 * r)) * (2 * dxu[0, :] - l * dxu[1, :]), (1 / (2 * r)) * (2 * dxu[0, :] + l * dxu[1, :])])


@pytest.mark.parametrize("seed", range(5))
def test_saturated_commands_never_exceed_the_wheel_limit_in_the_robotariums_arithmetic(seed):
    rng = np.random.default_rng(seed)
    wanted = np.column_stack([rng.uniform(-2.0, 2.0, 20000), rng.uniform(-40.0, 40.0, 20000)])
    wanted[:1000, 1] = 0.0  # straight: both wheels saturate at once
    wanted[1000:2000, 0] = 0.0  # turning on the spot
    scaled = scale_to_wheel_limit(wanted)
    wheels = np.abs(robotarium_wheel_speeds(scaled.T))
    assert (wheels > 12.5).sum() == 0  # strictly over, no tolerance: what it counts
    saturated = np.abs(robotarium_wheel_speeds(wanted.T)).max(axis=0) > 12.5
    assert saturated.sum() > 15000
    assert wheels.max(axis=0)[saturated].min() > 12.5 * (1 - 1e-5)  # and every saturated command still uses the limit


def test_scaled_over_limit_command_drives_the_same_arc_as_the_kinematic_robot(one_robot):
    kinematic = KinematicWorld(1)
    start = np.array([[0.0, 0.0, 0.0]])
    one_robot.reset(start)
    kinematic.reset(start)
    command = scale_to_wheel_limit(np.array([[0.3, 3.0]]))[0]
    for _ in range(45):
        physical, ideal = one_robot.step(np.array([command])), kinematic.step(np.array([command]))
    assert np.linalg.norm(physical.poses[0, :2] - ideal.poses[0, :2]) < 0.01


def test_robot_driven_into_a_wall_stops_there_and_the_boundary_check_says_inside(one_robot):
    one_robot.reset(np.array([[1.3, 0.0, 0.0]]))
    step = hold(one_robot, (0.2, 0.0), 150)  # 5 s at the wall
    assert step.poses[0, 0] == pytest.approx(1.6 - 0.055, abs=0.01)
    assert step.wall_contacts == 1
    assert not outside_arena(step.poses)[0]  # the Robotarium counts centres outside the arena: this one is in


def test_pybullet_and_kinematic_trajectories_stay_within_2_cm_over_10_s():
    n = 4
    physical, ideal = PyBulletWorld(n), KinematicWorld(n)
    start = np.array([[0.0, 0.0, 0.0], [0.6, 0.2, 2.5], [-0.6, -0.3, 2.0], [-0.2, 0.5, -1.0]])
    ideal.reset(physical.reset(start).poses)
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(10):  # ten segments of one second with random commands inside the limits
        command = scale_to_wheel_limit(np.column_stack([rng.uniform(0.0, 0.12, n), rng.uniform(-0.8, 0.8, n)]))
        for _ in range(ONE_SECOND_TICKS + 1):
            a, b = physical.step(command), ideal.step(command)
            worst = max(worst, float(np.linalg.norm(a.poses[:, :2] - b.poses[:, :2], axis=1).max()))
    physical.close()
    assert np.abs(b.poses[:, :2]).max() < 1.3, "the test drove a robot to a wall"
    assert worst < 0.02


def test_render_frame_gives_an_rgb_image_of_the_arena(one_robot):
    one_robot.reset(np.array([[0.0, 0.0, 0.0]]))
    frame = one_robot.render_frame(width=64, height=40)
    assert frame.shape == (40, 64, 3) and frame.dtype == np.uint8
    assert frame.std() > 0  # not a blank image


def test_goal_markers_are_visual_only(one_robot):
    one_robot.reset(np.array([[0.0, 0.0, 0.0]]))
    one_robot.show_goals(np.array([[0.05, 0.0]]))  # right under the robot's path
    step = hold(one_robot, (0.1, 0.0), 15)
    assert step.robot_contacts == 0 and step.poses[0, 0] > 0.04
    assert one_robot.client.getNumBodies() == 1 + 4 + 1 + 1  # ground, walls, robot, marker


@pytest.mark.parametrize("apart_m,touching", [(0.125, False), (0.105, True)])
def test_robots_touch_with_their_chassis_discs_not_with_their_wheels(apart_m, touching):
    """Side by side, facing opposite ways, so that their wheels (on the chassis' rim, sticking out of the 0.11 m disc)
    face each other: 0.125 m apart only the wheels would meet, 0.105 m apart the chassis do."""
    world = PyBulletWorld(2)
    step = world.reset(np.array([[0.0, 0.0, 0.0], [0.0, apart_m, np.pi]]))
    world.close()
    assert step.robot_contacts == int(touching)


def test_two_robots_side_by_side_turn_away_from_each_other():
    """Two robots 0.125 m apart, facing opposite ways, each turning away from the other on the spot: their wheels
    used to lock against each other's (friction 1.0) and hold both for the rest of the run."""
    world = PyBulletWorld(2)
    world.reset(np.array([[0.0, 0.0, 0.0], [0.0, 0.125, np.pi]]))
    step = hold(world, (0.0, -1.0), ONE_SECOND_TICKS)
    world.close()
    turned = (step.poses[:, 2] - np.array([0.0, np.pi]) + np.pi) % (2 * np.pi) - np.pi
    assert turned == pytest.approx([-1.0, -1.0], abs=0.1)

"""The unicycle barrier certificate with the arena boundary: safe, minimal, explicit when it cannot solve."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.barrier_casadi import solve_casadi
from controllers.barrier_certificates import BarrierSettings, filter_commands, solve_cvxopt
from world.accounting import outside_arena, too_close_pairs
from world.gternal import wheel_speeds
from world.kinematic import unicycle_arc


def random_team(seed: int, n: int = 8):
    rng = np.random.default_rng(seed)
    poses = np.column_stack([rng.uniform(-1.3, 1.3, n), rng.uniform(-0.7, 0.7, n), rng.uniform(-np.pi, np.pi, n)])
    commands = np.column_stack([rng.uniform(0.0, 0.2, n), rng.uniform(-2.0, 2.0, n)])
    return poses, commands


@pytest.mark.parametrize("seed", range(5))
def test_the_testbed_and_the_package_solvers_agree(seed):
    poses, commands = random_team(seed)
    casadi, cvxopt = filter_commands(poses, commands, solve=solve_casadi), filter_commands(poses, commands, solve=solve_cvxopt)
    assert casadi.ok and cvxopt.ok
    np.testing.assert_allclose(casadi.commands, cvxopt.commands, atol=1e-5)


def test_the_package_solver_is_unaffected_by_the_global_cvxopt_options_the_robotarium_sets(monkeypatch):
    from cvxopt import solvers

    for key, value in {"reltol": 1e-2, "feastol": 1e-2, "maxiters": 50, "abstol": 1e-2}.items():
        monkeypatch.setitem(solvers.options, key, value)
    for seed in range(5):
        poses, commands = random_team(seed)
        np.testing.assert_allclose(filter_commands(poses, commands).commands,
                                   filter_commands(poses, commands, solve=solve_casadi).commands, atol=1e-5)
    assert solvers.options["maxiters"] == 50  # and leaves them as it found them


def test_commands_that_are_already_safe_pass_unchanged():
    poses = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, np.pi]])
    commands = np.array([[0.05, 0.1], [0.05, -0.1]])
    result = filter_commands(poses, commands)
    np.testing.assert_allclose(result.commands, commands, atol=1e-6)


def drive(poses, commands, ticks, dt=0.033):
    for _ in range(ticks):
        result = filter_commands(poses, commands)
        assert result.ok, result.status
        assert np.abs(wheel_speeds(result.commands)).max() <= 12.5 + 1e-6
        poses = unicycle_arc(poses, result.commands, dt)
        yield poses


def test_robots_driven_head_on_never_come_too_close_by_the_robotarium_check():
    poses = np.array([[-0.6, 0.0, 0.0], [0.6, 0.01, np.pi], [0.0, -0.6, np.pi / 2]])
    commands = np.array([[0.2, 0.0], [0.2, 0.0], [0.2, 0.0]])
    for poses in drive(poses, commands, 300):
        assert too_close_pairs(poses) == []


def test_a_robot_driven_at_a_wall_stays_in_the_arena():
    poses = np.array([[1.2, 0.5, 0.3]])  # one robot: walls and speed still apply
    for poses in drive(poses, np.array([[0.2, 0.0]]), 200):
        assert not outside_arena(poses).any()
    assert poses[0, 0] < 1.6 and poses[0, 1] < 1.0


def test_an_infeasible_problem_stops_everyone_and_says_so():
    poses = np.array([[1.7, 0.0, 0.0], [0.0, 0.0, 0.0]])  # outside the wall, with almost no speed allowed
    result = filter_commands(poses, np.array([[0.1, 0.0], [0.1, 0.0]]), BarrierSettings(max_speed_m_s=1e-4), solve=solve_casadi)
    assert not result.ok and result.status.startswith("casadi")
    assert np.abs(result.commands).max() == 0.0


def test_the_package_solver_reports_infeasibility_too():
    poses = np.array([[1.7, 0.0, 0.0]])
    result = filter_commands(poses, np.array([[0.1, 0.0]]), BarrierSettings(max_speed_m_s=1e-4), solve=solve_cvxopt)
    assert not result.ok and result.status.startswith("cvxopt")


@pytest.mark.parametrize("seed", range(20))
def test_one_robots_exact_projection_equals_the_qp_solver(seed):
    from controllers.barrier_certificates import project_onto_polygon, robot_constraints, solve_cvxopt

    poses, commands = random_team(seed, n=6)
    poses[1, :2] = poses[0, :2] + [0.2, 0.02]  # a close neighbour, so that rows are active
    A, b = robot_constraints(poses, 0)
    desired = np.array([0.15, 0.05]) * (1 if seed % 2 else -1)
    expected, status = solve_cvxopt(desired, A, b)
    assert status == "optimal"
    np.testing.assert_allclose(project_onto_polygon(desired, A, b), expected, atol=1e-6)


def test_one_robots_filter_stops_and_says_so_when_no_velocity_is_safe():
    from controllers.barrier_certificates import filter_robot_command

    poses = np.array([[1.7, 0.0, 0.0], [0.0, 0.0, 0.0]])
    result = filter_robot_command(poses, 0, np.array([0.1, 0.0]), BarrierSettings(max_speed_m_s=1e-4))
    assert not result.ok and np.abs(result.commands).max() == 0.0

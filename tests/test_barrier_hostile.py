"""The barrier certificate against a hostile nominal controller, judged by the stand-in Robotarium's checks.

100 randomized runs, 2 to 20 robots, 250 steps (8.25 s) each: robots chase each other or drive at the
walls at full speed and with more turn than the wheels allow (``robotarium_bridge.stress``).
"""

from __future__ import annotations

import pytest

from robotarium_bridge.stress import hostile_run

pytestmark = pytest.mark.integration  # hundreds of hostile runs through the certificates: make test-all

RUNS = 100
TICKS = 250


def team_size(seed: int) -> int:
    return 2 + seed % 19  # 2..20, every size five or six times


def rejected(run) -> bool:
    return bool(run.robots_too_close or run.robots_outside_boundaries)


def test_the_hostile_controller_unfiltered_is_rejected_by_the_robotarium_checks():
    runs = [hostile_run(seed, team_size(seed), TICKS, filtered=False) for seed in range(10)]
    assert all(rejected(run) for run in runs), [run for run in runs if not rejected(run)]
    assert all(run.exceeded_actuator_limits > 0 for run in runs)


def check_hostile_runs(solver: str) -> None:
    failures = []
    for seed in range(RUNS):
        run = hostile_run(seed, team_size(seed), TICKS, solver=solver)
        if rejected(run) or run.exceeded_actuator_limits or run.infeasible_calls:
            failures.append(run)
    assert failures == []


def test_the_package_solver_keeps_100_hostile_runs_free_of_collisions_boundary_and_actuator_errors():
    check_hostile_runs("cvxopt")


@pytest.mark.slow
def test_the_testbed_solver_keeps_100_hostile_runs_free_of_collisions_boundary_and_actuator_errors():
    check_hostile_runs("casadi")


def test_robots_that_each_filter_their_own_command_keep_40_hostile_runs_free_of_errors():
    failures = []
    for seed in range(40):
        run = hostile_run(seed, team_size(seed), TICKS, decentralised=True)
        if rejected(run) or run.exceeded_actuator_limits or run.infeasible_calls:
            failures.append(run)
    assert failures == []

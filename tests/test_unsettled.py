"""How robots that never settle end a run (agents/unsettled.py), on paths written out: stuck beside a robot, at a
wall or alone, held by the certificate, or still moving; and a certificate's deadlock in fast mode."""

import math

import numpy as np
import pytest

import os

from agents.fast_run import run_fast
from agents.launcher import load_experiment, run_cosim
from agents.metrics import team_metrics
from agents.unsettled import AT_WALL_M, HELD_FOR_S, STUCK_DISPLACEMENT_M, STUCK_WINDOW_S
from controllers.classical_checkpoint import write_classical_checkpoint
from controllers.robot_runtime import HOLD_SHARE, HOLD_WANTED_M_S, BarrierRecord

PERIOD_S = 0.033
TICKS = round(2 * STUCK_WINDOW_S / PERIOD_S)


def held(*xys) -> np.ndarray:
    """(TICKS + 1, n, 3) poses of robots standing still at ``xys`` (m)."""
    poses = np.zeros((TICKS + 1, len(xys), 3))
    poses[:, :, :2] = np.asarray(xys, dtype=float)[None]
    return poses


def ends(poses: np.ndarray, goals, held_s=None) -> list[str]:
    metrics = team_metrics(poses, np.asarray(goals, dtype=float), PERIOD_S, {}, [], {}, held_s=held_s)
    return [robot["end"] for robot in metrics["per_robot"]]


def test_a_robot_held_off_its_goal_by_one_resting_on_its_own_is_stuck_beside_a_robot():
    poses = held((0.0, 0.0), (0.2, 0.0))
    assert ends(poses, [(0.5, 0.0), (0.2, 0.0)]) == ["stuck_beside_a_robot", "settled"]


def test_a_robot_standing_still_with_no_robot_near_is_stuck_alone():
    poses = held((0.0, 0.0), (1.0, 0.0))
    assert ends(poses, [(0.5, 0.0), (1.0, 0.0)]) == ["stuck_alone", "settled"]


def test_a_robot_jittering_in_place_is_stuck():
    poses = held((0.0, 0.0), (0.2, 0.0))
    poses[1::2, 0, 0] += 0.02  # 2 cm back and forth every tick: a long path, no net move
    assert ends(poses, [(0.5, 0.0), (0.2, 0.0)])[0] == "stuck_beside_a_robot"


def test_a_robot_still_on_its_way_at_the_end_is_moving():
    poses = held((0.0, 0.0), (0.2, 0.0))
    poses[:, 0, 0] = np.linspace(-1.5, 0.0, TICKS + 1)  # arriving from afar, about 0.75 m in the last window
    assert ends(poses, [(0.5, 0.0), (0.2, 0.0)])[0] == "moving"


@pytest.mark.parametrize("centre", [(1.53, 0.3), (-0.4, -0.95)])
def test_a_robot_standing_still_against_a_wall_with_no_robot_near_is_stuck_at_a_wall(centre):
    poses = held(centre, (0.0, 0.0))
    assert ends(poses, [(0.5, 0.0), (0.0, 0.0)]) == ["stuck_at_a_wall", "settled"]


def test_a_robot_standing_still_a_little_further_from_the_wall_is_stuck_alone():
    poses = held((-0.4, -1.0 + AT_WALL_M + 0.01), (0.0, 0.0))
    assert ends(poses, [(0.5, 0.0), (0.0, 0.0)]) == ["stuck_alone", "settled"]


def test_a_slow_creep_just_under_the_threshold_is_stuck_and_just_over_is_moving():
    window = round(STUCK_WINDOW_S / PERIOD_S)
    for net_m, end in ((0.9 * STUCK_DISPLACEMENT_M, "stuck_alone"), (1.1 * STUCK_DISPLACEMENT_M, "moving")):
        poses = held((0.0, 0.0))
        poses[-window - 1:, 0, 0] = np.linspace(0.0, net_m, window + 1)
        assert ends(poses, [(1.0, 0.0)]) == [end]


def test_the_team_counts_its_stuck_robots():
    poses = held((0.0, 0.0), (0.2, 0.0), (1.0, 0.5), (-1.0, -0.5), (-1.0, 0.95))
    goals = np.array([(0.5, 0.0), (0.2, 0.0), (1.3, 0.5), (-1.0, -0.5), (-1.0, 0.5)])
    metrics = team_metrics(poses, goals, PERIOD_S, {}, [], {})
    assert (metrics["robots_stuck_beside_a_robot"], metrics["robots_stuck_alone"], metrics["robots_stuck_at_a_wall"]) == (
        1, 1, 1)
    assert metrics["time_to_goal_censored"] == 3


def test_a_summary_row_writes_its_stuck_robots_or_a_dash():
    from agents.sweep import stuck_text
    row = {"robots_stuck_beside_a_robot": 1.25, "robots_stuck_alone": 0.5, "robots_held_by_the_certificate": 2.0,
           "robots_stuck_at_a_wall": 0.25}
    assert stuck_text(row, "robots_stuck_beside_a_robot", 1) == "1.2 / 0.5 / 2.0 / 0.2"
    assert stuck_text({**row, "robots_held_by_the_certificate": float("nan")}, "", 1) == "1.2 / 0.5 / - / 0.2"
    assert stuck_text({**row, "robots_stuck_at_a_wall": float("nan")}, "", 1) == "1.2 / 0.5 / 2.0 / -"
    assert stuck_text({key: float("nan") for key in row}, "robots_stuck_beside_a_robot", 1) == "-"


def test_a_stuck_robot_the_certificate_has_held_long_enough_is_held_by_the_certificate():
    poses = held((0.0, 0.0), (0.2, 0.0))
    goals = [(0.5, 0.0), (0.2, 0.0)]
    assert ends(poses, goals, held_s=[HELD_FOR_S, 0.0]) == ["held_by_the_certificate", "settled"]
    assert ends(poses, goals, held_s=[0.9 * HELD_FOR_S, 0.0])[0] == "stuck_beside_a_robot"


def test_a_robot_held_but_still_moving_is_moving():
    poses = held((0.0, 0.0), (0.2, 0.0))
    poses[:, 0, 0] = np.linspace(-1.5, 0.0, TICKS + 1)
    assert ends(poses, [(0.5, 0.0), (0.2, 0.0)], held_s=[2 * HELD_FOR_S, 0.0])[0] == "moving"


def test_a_hold_counts_ticks_asking_to_move_and_getting_little_and_a_free_tick_ends_it():
    record = BarrierRecord()
    wanted = 2 * HOLD_WANTED_M_S
    for _ in range(3):
        record.count_hold(wanted, 0.9 * HOLD_SHARE * wanted)
    record.count_hold(0.5 * HOLD_WANTED_M_S, 0.0)  # asking for little: neither held nor free
    assert (record.holds, record.held_since_free) == (3, 3)
    record.count_hold(wanted, 1.1 * HOLD_SHARE * wanted)
    assert (record.holds, record.held_since_free) == (3, 0)
    assert BarrierRecord.total([record, record]).as_metrics()["barrier_holds"] == 6


HEAD_ON_AT_REST = """
checkpoint = "{checkpoint}"
robots = 2
profile = "perfect"
barrier_certificate = {barrier}
round_deadline_s = 30.0
[world]
backend = "kinematic"
ticks = {ticks}
command_deadline_s = 30.0
starts = [-0.6, 0.0, 0.0, 0.0, 0.0, 0.0]
goals = [0.6, 0.0, 0.0, 0.0]
"""
"""Robot 1 rests on its goal at the centre, on robot 0's straight way to its own, both heading along it: PD to the goal
drives robot 0 straight at robot 1, and the certificate, taking away the part of its command towards robot 1, leaves it
nothing to go round by (exactly in line; a resting robot turned across the line lets it slide past, as crowds often do)."""


def head_on_at_rest(folder, certificate: bool):
    """The experiment file of HEAD_ON_AT_REST for PD to the goal, 2 STUCK_WINDOW_S long (patient deadlines, as
tests/conftest.py's: a busy machine only slows the co-simulation)."""
    checkpoint = write_classical_checkpoint(folder / "pd", separation_gain=0.0)
    ticks = math.ceil((2 * STUCK_WINDOW_S) / 0.033)
    experiment = folder / "head_on.toml"
    experiment.write_text(HEAD_ON_AT_REST.format(checkpoint=checkpoint, barrier=str(certificate).lower(), ticks=ticks))
    return experiment


@pytest.mark.parametrize("certificate", [True, False])
def test_a_robot_driven_straight_at_one_at_rest_is_held_by_the_certificate_and_passes_without_it(tmp_path, certificate):
    metrics = run_fast(load_experiment(head_on_at_rest(tmp_path, certificate), {})[0])
    robot_ends = [robot["end"] for robot in metrics["per_robot"]]
    if certificate:
        assert robot_ends == ["held_by_the_certificate", "settled"]
        assert metrics["robots_held_by_the_certificate"] == 1 and metrics["barrier_holds"] >= HELD_FOR_S / 0.033
    else:  # the kinematic world has no bodies: robot 0 drives through robot 1 to its goal
        assert robot_ends == ["settled", "settled"] and metrics["robots_held_by_the_certificate"] == 0


@pytest.mark.integration  # a co-simulation of 600 ticks: make test-all
def test_the_cosimulation_finds_the_same_robot_held_from_its_agents_records(tmp_path):
    """The agents' BarrierRecords reach the launcher's metrics: the same ends as fast mode's."""
    experiment = head_on_at_rest(tmp_path, certificate=True)
    metrics = run_cosim(experiment, {"run": "held"}, out=open(os.devnull, "w"), runs_root=tmp_path / "cosim")
    assert metrics["problems"] == [], metrics["problems"]
    assert [robot["end"] for robot in metrics["per_robot"]] == ["held_by_the_certificate", "settled"]
    assert metrics["robots_held_by_the_certificate"] == 1 and metrics["barrier_holds"] > 0


def test_a_fast_run_hands_back_the_poses_of_every_tick_from_the_start(tmp_path):
    poses = []
    metrics = run_fast(load_experiment(head_on_at_rest(tmp_path, certificate=False), {})[0], pose_log=poses)
    assert len(poses) == math.ceil((2 * STUCK_WINDOW_S) / PERIOD_S) + 1 and poses[0].shape == (2, 3)
    assert poses[0][:, :2].tolist() == [[-0.6, 0.0], [0.0, 0.0]]
    final_distance = np.linalg.norm(poses[-1][0, :2] - np.array([0.6, 0.0]))
    assert final_distance == pytest.approx(metrics["per_robot"][0]["final_distance_m"])

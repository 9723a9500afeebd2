"""How robots that never settle end a run (agents/unsettled.py), on paths written out: stuck beside a robot, stuck
alone, or still moving."""

import numpy as np

from agents.metrics import team_metrics
from agents.unsettled import STUCK_DISPLACEMENT_M, STUCK_WINDOW_S

PERIOD_S = 0.033
TICKS = round(2 * STUCK_WINDOW_S / PERIOD_S)


def held(*xys) -> np.ndarray:
    """(TICKS + 1, n, 3) poses of robots standing still at ``xys`` (m)."""
    poses = np.zeros((TICKS + 1, len(xys), 3))
    poses[:, :, :2] = np.asarray(xys, dtype=float)[None]
    return poses


def ends(poses: np.ndarray, goals) -> list[str]:
    metrics = team_metrics(poses, np.asarray(goals, dtype=float), PERIOD_S, {}, [], {})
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


def test_a_slow_creep_just_under_the_threshold_is_stuck_and_just_over_is_moving():
    window = round(STUCK_WINDOW_S / PERIOD_S)
    for net_m, end in ((0.9 * STUCK_DISPLACEMENT_M, "stuck_alone"), (1.1 * STUCK_DISPLACEMENT_M, "moving")):
        poses = held((0.0, 0.0))
        poses[-window - 1:, 0, 0] = np.linspace(0.0, net_m, window + 1)
        assert ends(poses, [(1.0, 0.0)]) == [end]


def test_the_team_counts_its_stuck_robots():
    poses = held((0.0, 0.0), (0.2, 0.0), (2.0, 2.0), (-2.0, -2.0))
    metrics = team_metrics(poses, np.array([(0.5, 0.0), (0.2, 0.0), (2.5, 2.0), (-2.0, -2.0)]), PERIOD_S, {}, [], {})
    assert (metrics["robots_stuck_beside_a_robot"], metrics["robots_stuck_alone"]) == (1, 1)
    assert metrics["time_to_goal_censored"] == 2


def test_a_summary_row_writes_its_stuck_robots_or_a_dash():
    from agents.sweep import stuck_text
    row = {"robots_stuck_beside_a_robot": 1.25, "robots_stuck_alone": 0.5}
    assert stuck_text(row, "robots_stuck_beside_a_robot", 1) == "1.2 / 0.5"
    assert stuck_text({**row, "robots_stuck_alone": float("nan")}, "robots_stuck_beside_a_robot", 1) == "-"

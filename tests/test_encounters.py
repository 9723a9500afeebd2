"""The too-close pair-ticks split by encounter (agents/encounters.py), on two robots whose paths are written out."""

import numpy as np

from agents.encounters import ENCOUNTER_KEYS, too_close_encounters
from agents.metrics import team_metrics
from world.accounting import too_close_matrix

PERIOD_S = 0.033
SPEED_M_S = 0.1
TICKS = 60


def paths(first_xy, first_velocity, second_xy, second_velocity) -> np.ndarray:
    """(TICKS + 1, 2, 3) poses of two robots moving at constant velocities (m, m/s), each facing its own way."""
    t = np.arange(TICKS + 1)[:, None] * PERIOD_S
    poses = np.zeros((TICKS + 1, 2, 3))
    for robot, (xy, velocity) in enumerate(((first_xy, first_velocity), (second_xy, second_velocity))):
        poses[:, robot, :2] = np.asarray(xy) + t * np.asarray(velocity)
        poses[:, robot, 2] = np.arctan2(velocity[1], velocity[0]) if np.any(velocity) else 0.0
    return poses


def counts(poses: np.ndarray, goals) -> dict[str, int]:
    return too_close_encounters(poses, np.asarray(goals, dtype=float), PERIOD_S)


def only(name: str, result: dict[str, int]) -> None:
    others = {k: v for k, v in result.items() if k != f"too_close_{name}" and v}
    assert result[f"too_close_{name}"] > 0 and not others, result


def test_robots_driving_at_each_other_meet_head_on():
    poses = paths((-0.1, 0.0), (SPEED_M_S, 0.0), (0.1, 0.0), (-SPEED_M_S, 0.0))
    only("head_on", counts(poses, [(1.0, 0.0), (-1.0, 0.0)]))


def test_robots_driving_side_by_side_meet_the_same_way():
    poses = paths((0.0, 0.0), (SPEED_M_S, 0.0), (0.0, 0.12), (SPEED_M_S, 0.0))
    only("same_way", counts(poses, [(1.0, 0.0), (1.0, 0.12)]))


def test_robots_on_perpendicular_paths_meet_crossing():
    poses = paths((-0.1, 0.0), (SPEED_M_S, 0.0), (0.0, -0.1), (0.0, SPEED_M_S))
    only("crossing", counts(poses, [(1.0, 0.0), (0.0, 1.0)]))


def test_a_robot_passing_one_on_its_goal_meets_it_at_goal():
    poses = paths((-0.15, 0.1), (SPEED_M_S, 0.0), (0.0, 0.0), (0.0, 0.0))
    only("at_goal", counts(poses, [(1.0, 0.1), (0.0, 0.0)]))


def test_robots_pressed_together_away_from_their_goals_are_stalled():
    poses = paths((0.0, 0.0), (0.0, 0.0), (0.12, 0.0), (0.0, 0.0))
    result = counts(poses, [(1.0, 0.0), (-1.0, 0.0)])
    only("stalled", result)
    assert result["too_close_stalled"] == TICKS


def test_the_classes_add_up_to_the_too_close_pair_ticks():
    rng = np.random.default_rng(3)
    poses = np.cumsum(rng.normal(0.0, 0.01, size=(TICKS + 1, 5, 3)), axis=0)
    poses[0, :, :2] = rng.uniform(-0.15, 0.15, size=(5, 2))
    poses[1:, :, :2] += poses[0, None, :, :2]
    goals = poses[-1, :, :2] + rng.normal(0.0, 0.05, size=(5, 2))
    result = counts(poses, goals)
    assert sum(result.values()) == int(too_close_matrix(poses[1:]).sum()) > 0, result
    assert set(result) == set(ENCOUNTER_KEYS)


def test_team_metrics_carry_the_encounters():
    poses = paths((-0.1, 0.0), (SPEED_M_S, 0.0), (0.1, 0.0), (-SPEED_M_S, 0.0))
    metrics = team_metrics(poses, np.array([(1.0, 0.0), (-1.0, 0.0)]), PERIOD_S, {}, [], {})
    assert metrics["too_close_head_on"] > 0
    assert all(key in metrics for key in ENCOUNTER_KEYS)


def test_a_summary_row_without_encounters_writes_a_dash():
    from agents.sweep import encounters_text

    recorded = {key: float(i) for i, key in enumerate(ENCOUNTER_KEYS)}
    assert encounters_text(recorded, "too_close_at_goal", 0) == "0 / 1 / 2 / 3 / 4"
    assert encounters_text({**recorded, "too_close_stalled": float("nan")}, "too_close_at_goal", 0) == "0 / 1 / 2 / 3 / -"
    assert encounters_text({key: float("nan") for key in recorded}, "too_close_at_goal", 0) == "-"

"""The longest stretch one pair stays too close (agents/metrics.py ``longest_too_close_s``): a jam, beside the count."""

from __future__ import annotations

import numpy as np
import pytest

from agents.fast_run import run_fast
from agents.launcher import load_experiment
from tests.crossing import write_crossing
from world.accounting import Accounting, longest_too_close_ticks, too_close_matrix

APART_M = 1.0
CLOSE_M = 0.1  # within the 0.135 m too-close distance, as the forward-shifted centres (all heading the same way) are


def line_of_three(close_pairs_per_tick: list[set[tuple[int, int]]]) -> np.ndarray:
    """(T, 3, 3) poses of three robots heading +x: robot 1 is at the origin, robot 0 left of it and robot 2 right of it,
    each CLOSE_M from it in the ticks where its pair with robot 1 is listed, APART_M otherwise."""
    poses = np.zeros((len(close_pairs_per_tick), 3, 3))
    for t, pairs in enumerate(close_pairs_per_tick):
        poses[t, 0, 0] = -(CLOSE_M if (0, 1) in pairs else APART_M)
        poses[t, 2, 0] = CLOSE_M if (1, 2) in pairs else APART_M
    return poses


def test_the_longest_stretch_is_one_pairs_most_consecutive_too_close_ticks():
    ticks = [set(), {(0, 1)}, {(0, 1)}, {(0, 1), (1, 2)}, {(0, 1)}, set(), {(0, 1), (1, 2)}, {(1, 2)}, {(1, 2)}]
    assert longest_too_close_ticks(line_of_three(ticks)) == 4  # pair (0, 1), ticks 1-4; (1, 2) at most 3


def test_pairs_that_take_turns_make_many_pair_ticks_and_no_long_stretch():
    ticks = [{(0, 1)} if t % 2 else {(1, 2)} for t in range(20)]
    poses = line_of_three(ticks)
    assert int(too_close_matrix(poses).sum()) == 20
    assert longest_too_close_ticks(poses) == 1


def test_a_team_that_never_comes_too_close_has_no_stretch():
    assert longest_too_close_ticks(line_of_three([set()] * 5)) == 0


def test_the_stretch_uses_the_worlds_too_close_test():
    poses = line_of_three([{(0, 1)}, {(0, 1), (1, 2)}, set()])
    accounting = Accounting(3)
    for tick in poses:
        accounting.count_tick(tick, np.zeros((3, 2)), np.ones(3, dtype=bool))
    assert accounting.too_close == int(too_close_matrix(poses).sum()) == 3


@pytest.mark.parametrize("certificate", ["false", "true"])
def test_a_crossing_reports_its_longest_stretch_within_its_pair_ticks(tmp_path, certificate):
    """Four robots of the shipped policy cross head-on in pairs (tests/crossing.py), in fast mode."""
    experiment = write_crossing(tmp_path / "crossing.toml", certificate == "true")
    config, _ = load_experiment(experiment, {})
    metrics = run_fast(config)
    tick_s = config.world_config().control_period_s
    if certificate == "true":
        assert metrics["collisions"] == 0 and metrics["longest_too_close_s"] == 0.0
    else:
        assert metrics["collisions"] > 0, "unfiltered, the crossing must bring robots too close"
        assert tick_s <= metrics["longest_too_close_s"] <= metrics["collisions"] * tick_s

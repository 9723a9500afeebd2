"""The Robotarium stand-in behaves as the real V2 simulator does (REFERENCE.md 4b), one behaviour per test."""

from __future__ import annotations

import sys
import time

import numpy as np
import pytest

from robotarium_bridge.rehearse import STANDIN

sys.path.insert(0, str(STANDIN))
import rps.robotarium as robotarium  # noqa: E402  (the stand-in, as a rehearsal puts it on the path)
from rps.utilities.misc import generate_initial_poses  # noqa: E402

Robotarium = robotarium.Robotarium
TWO_APART = np.array([[-0.5, 0.5], [0.0, 0.0], [0.0, 0.0]])


def placed(poses=TWO_APART, **options) -> Robotarium:
    """A stand-in whose robots start where they are asked to (no drive onto the testbed), not throttled."""
    poses = np.asarray(poses, dtype=float)
    return Robotarium(number_of_robots=poses.shape[1], initial_conditions=poses, sim_in_real_time=False,
                      skip_initialization=True, **options)


def step_with(r: Robotarium, commands) -> None:
    r.get_poses()
    r.set_velocities(np.arange(r.number_of_robots), np.asarray(commands, dtype=float))
    r.step()


# ----- constructor -----------------------------------------------------------------------------------------


def test_constructor_defaults_are_no_figure_and_real_time():
    r = Robotarium(number_of_robots=2, initial_conditions=TWO_APART, skip_initialization=True)
    assert r.show_figure is False and r._sim_in_real_time is True


def test_real_time_is_throttled_to_the_time_step():
    r = Robotarium(number_of_robots=2, initial_conditions=TWO_APART, skip_initialization=True)
    started = time.monotonic()
    for _ in range(6):
        step_with(r, np.zeros((2, 2)))
    assert time.monotonic() - started >= 5 * 0.033


@pytest.mark.parametrize("keywords", [{"number_of_robots": np.int64(2)}, {"number_of_robots": 2.0},
                                      {"number_of_robots": 2, "show_figure": 1},
                                      {"number_of_robots": 2, "sim_in_real_time": "no"},
                                      {"number_of_robots": 2, "use_distance_sensors": None},
                                      {"number_of_robots": 2, "initial_conditions": [[0.0, 1.0], [0.0, 0.0], [0.0, 0.0]]}])
def test_constructor_asserts_the_types_of_its_keywords(keywords):
    with pytest.raises(AssertionError):
        Robotarium(skip_initialization=True, **keywords)


def test_number_of_robots_defaults_to_an_invalid_value():
    with pytest.raises(AssertionError, match=">= 0 and <= 50"):
        Robotarium()


@pytest.mark.parametrize("n", [-1, 51])
def test_number_of_robots_outside_0_to_50_is_refused(n):
    with pytest.raises(AssertionError, match=">= 0 and <= 50"):
        Robotarium(number_of_robots=n, skip_initialization=True)


def test_more_robots_than_charger_slots_cannot_start_even_when_the_limit_allows_them():
    with pytest.raises(ValueError):
        Robotarium(number_of_robots=23, initial_conditions=np.zeros((3, 23)), skip_initialization=True)


def test_zero_robots_without_initial_conditions_fails_as_the_real_one_does():
    with pytest.raises(AssertionError, match="positive integer"):
        Robotarium(number_of_robots=0, skip_initialization=True)


def test_without_initial_conditions_robots_start_0_5_m_apart_in_2_75_by_1_75_m():
    r = Robotarium(number_of_robots=6, sim_in_real_time=False, skip_initialization=True)
    x = r.get_poses()
    gaps = np.linalg.norm(x[:2, :, None] - x[:2, None], axis=0) + np.eye(6) * 9
    assert gaps.min() >= 0.5 and np.abs(x[0]).max() <= 2.75 / 2 and np.abs(x[1]).max() <= 1.75 / 2


def test_unknown_keywords_are_ignored_and_named_in_the_verdict():
    r = placed(initial_condition=TWO_APART)  # a typo the real simulator ignores silently
    assert r.ignored_keywords == ["initial_condition"]
    assert any("initial_condition" in line for line in r.verdict()["warnings"])


# ----- calls -----------------------------------------------------------------------------------------------


def test_get_poses_once_per_step():
    r = placed()
    r.get_poses()
    with pytest.raises(AssertionError, match="once per call of step"):
        r.get_poses()


def test_step_needs_get_poses_first():
    r = placed()
    step_with(r, np.zeros((2, 2)))
    with pytest.raises(AssertionError, match="get_poses before"):
        r.step()


def test_set_velocities_checks_only_the_column_count():
    r = placed()
    r.get_poses()
    with pytest.raises(AssertionError, match="Column count"):
        r.set_velocities(np.arange(3), np.zeros((2, 3)))
    r.set_velocities(np.arange(2), np.full((2, 2), np.nan))  # accepted, as the real one does; counted for the verdict
    r.step()
    assert r.non_finite_commands == 2 and r._errors == {}


# ----- initialization ---------------------------------------------------------------------------------------


def test_charger_slots_are_11_columns_at_the_top_and_bottom_facing_in():
    slots = generate_initial_poses(22, width=3.2 - 0.11, height=2.0 - 0.11)
    assert sorted(set(np.round(slots[0], 3))) == pytest.approx(np.linspace(-1.545, 1.545, 11).round(3))
    assert set(np.round(slots[1], 3)) == {-0.945, 0.945}
    assert np.allclose(slots[2], np.where(slots[1] < 0, np.pi / 2, -np.pi / 2))


def test_initialization_drives_from_charger_slots_to_the_initial_conditions():
    goals = np.array([[-0.6, 0.0, 0.6], [0.2, -0.3, 0.25], [0.0, 1.0, -2.0]])
    r = Robotarium(number_of_robots=3, initial_conditions=goals, sim_in_real_time=False)
    x = r.get_poses()
    assert r.initialization_iterations > 50 and r._iteration == r.initialization_iterations
    assert np.linalg.norm(x[:2] - goals[:2], axis=0).max() <= 0.05
    assert np.abs(np.angle(np.exp(1j * (x[2] - goals[2])))).max() <= 0.2


def test_initialization_counts_no_errors_though_its_commands_exceed_the_wheel_limit():
    goals = np.array([[-0.9, -0.45, 0.0, 0.45, 0.9], [0.0, 0.3, 0.0, -0.3, 0.0], [0.0, 1.0, 2.0, -1.0, 3.0]])
    over = []

    class Watched(Robotarium):
        def set_velocities(self, ids, velocities):
            over.append(bool(np.any(np.abs(self.wheel_speeds(velocities)) > 12.5)))
            super().set_velocities(ids, velocities)

    r = Watched(number_of_robots=5, initial_conditions=goals, sim_in_real_time=False)
    assert any(over)  # the real drive's barrier asks for more than the wheels give
    assert r._errors == {}


def test_skip_initialization_places_the_robots_directly():
    r = placed()
    assert r.initialization_iterations == 0 and np.array_equal(r.get_poses(), TWO_APART)


def test_a_rehearsal_forces_the_initialization_as_the_verifier_does(monkeypatch):
    monkeypatch.setenv("PHMARL_STANDIN_FORCE_INITIALIZATION", "1")
    r = placed()
    assert r.initialization_iterations > 0
    assert any("skip_initialization" in line for line in r.verdict()["warnings"])


def test_the_seed_repeats_the_charger_slots_and_another_changes_them(monkeypatch):
    def starts(seed):
        monkeypatch.setenv("PHMARL_STANDIN_SEED", str(seed))
        return Robotarium(number_of_robots=4, initial_conditions=np.zeros((3, 4)), skip_initialization=True,
                          sim_in_real_time=False)._poses_at_chargers

    assert np.array_equal(starts(1), starts(1)) and not np.array_equal(starts(1), starts(2))


def test_a_robot_stuck_150_steps_gets_a_waypoint_and_the_drive_still_ends():
    # two robots whose straight paths cross head-on: the barrier stalls them until one takes a waypoint
    waypoints = []

    class Watched(Robotarium):
        def _random_waypoint(self, pose):
            waypoints.append(self._iteration)
            return super()._random_waypoint(pose)

    r = Watched(number_of_robots=2, initial_conditions=np.array([[0.0, 0.0], [0.6, -0.6], [0.0, 0.0]]),
                sim_in_real_time=False)
    x = r.get_poses()
    assert waypoints and min(waypoints) > 150
    assert r.initialization_reached and np.linalg.norm(x[:2] - np.array([[0.0, 0.0], [0.6, -0.6]]), axis=0).max() <= 0.05


# ----- counting ---------------------------------------------------------------------------------------------


def test_errors_are_counted_on_the_poses_before_integration():
    r = placed(np.array([[1.603], [0.0], [np.pi]]))  # outside, driving back in: inside after this step
    step_with(r, [[0.2], [0.0]])
    assert r._errors == {"robots_outside_boundaries": 1} and r.get_poses()[0, 0] < 1.6
    r = placed(np.array([[1.599], [0.0], [0.0]]))  # inside, driving out: counted on the next step only
    step_with(r, [[0.2], [0.0]])
    assert r._errors == {}
    step_with(r, [[0.0], [0.0]])
    assert r._errors == {"robots_outside_boundaries": 1}


def test_boundary_errors_count_once_per_step_however_many_robots_are_out():
    r = placed(np.array([[1.7, -1.7], [0.0, 0.0], [0.0, 0.0]]))
    step_with(r, np.zeros((2, 2)))
    assert r._errors == {"robots_outside_boundaries": 1}


def test_too_close_counts_every_pair_within_0_135_m_inclusive_of_the_shifted_centres():
    at_limit = placed(np.array([[0.0, 0.135], [0.0, 0.0], [np.pi / 2, np.pi / 2]]))  # shifted alike: 0.135 apart
    step_with(at_limit, np.zeros((2, 2)))
    assert at_limit._errors == {"robots_too_close": 1}
    apart = placed(np.array([[0.0, 0.1351], [0.0, 0.0], [np.pi / 2, np.pi / 2]]))
    step_with(apart, np.zeros((2, 2)))
    assert apart._errors == {}
    three = placed(np.array([[0.0, 0.06, 0.03], [0.0, 0.0, 0.05], [0.0, 0.0, 0.0]]))
    step_with(three, np.zeros((2, 3)))
    assert three._errors == {"robots_too_close": 3}


def test_too_close_uses_the_centres_shifted_0_025_m_along_the_headings():
    facing = placed(np.array([[0.0, 0.18], [0.0, 0.0], [0.0, np.pi]]))  # 0.18 apart, shifted towards each other: 0.13
    step_with(facing, np.zeros((2, 2)))
    assert facing._errors == {"robots_too_close": 1}
    back_to_back = placed(np.array([[0.0, 0.12], [0.0, 0.0], [np.pi, 0.0]]))  # shifted away: 0.17
    step_with(back_to_back, np.zeros((2, 2)))
    assert back_to_back._errors == {}


def test_actuator_counts_a_wheel_strictly_above_12_5_with_no_tolerance():
    r = placed(np.array([[0.0], [0.0], [0.0]]))
    step_with(r, [[12.5 * 0.016 * (1 - 1e-9)], [0.0]])
    assert r._errors == {}
    step_with(r, [[12.5 * 0.016 * (1 + 1e-12)], [0.0]])
    assert r._errors == {"exceeded_actuator_limits": 1}


def test_actuator_counts_once_per_step_and_then_clips_each_wheel_separately():
    r = placed()
    step_with(r, [[0.2, 0.3], [3.0, 0.0]])  # both robots over
    assert r._errors == {"exceeded_actuator_limits": 1}
    # robot 0: the right wheel clipped to 12.5 rad/s, the left kept: the arc bends
    left, right = (2 * 0.2 - 0.11 * 3.0) / 0.032, 12.5
    assert r.get_poses()[0, 0] == pytest.approx(-0.5 + 0.033 * 0.016 * (left + right) / 2, rel=1e-9)


def test_there_is_no_separate_speed_clip_beyond_the_wheels():
    r = placed(np.array([[0.0], [0.0], [0.0]]))
    step_with(r, [[0.19], [0.0]])
    assert r.get_poses()[0, 0] == pytest.approx(0.033 * 0.19)


def test_error_keys_appear_only_once_non_zero_with_the_real_names():
    r = placed(np.array([[1.7, 1.7], [0.0, 0.05], [0.0, 0.0]]))
    assert r._errors == {}
    step_with(r, [[0.3, 0.0], [0.0, 0.0]])
    assert set(r._errors) == {"robots_outside_boundaries", "robots_too_close", "exceeded_actuator_limits"}


# ----- the verdict and cvxopt -------------------------------------------------------------------------------


def test_the_verdict_counts_the_initialization_in_the_robotarium_time():
    r = Robotarium(number_of_robots=2, initial_conditions=TWO_APART, sim_in_real_time=False)
    for _ in range(10):
        step_with(r, np.zeros((2, 2)))
    verdict = r.verdict()
    assert verdict["iterations"] == 10 and verdict["initialization_iterations"] == r.initialization_iterations > 0
    assert verdict["duration_s"] == pytest.approx((10 + r.initialization_iterations) * 0.033)
    assert verdict["accepted"] and verdict["python"] and verdict["libraries"]["numpy"] == np.__version__


def test_importing_the_simulator_sets_cvxopts_global_options():
    from cvxopt import solvers

    assert solvers.options["show_progress"] is False
    assert (solvers.options["reltol"], solvers.options["feastol"], solvers.options["maxiters"]) == (1e-2, 1e-2, 50)

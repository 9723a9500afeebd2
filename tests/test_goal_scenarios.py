"""The navigation scenarios' rewards, observations and placement, on hand-computed cases with real VMAS."""

from __future__ import annotations

import math

import pytest
import torch

from world.scenarios.goal_team import sample_separated
from world.scenarios.robotarium_navigation import POLICY_DT_S
from world.scenarios.robotarium_navigation_native import GTERNAL_BODY_RADIUS_M, grip_contacts
from training.team_env import TeamEnv


def placed(scenario: str, starts: list, goals: list) -> TeamEnv:
    env = TeamEnv(scenario, n_robots=len(starts), num_envs=1, seed=0)
    env.place(torch.tensor([starts], dtype=torch.float32), torch.tensor([goals], dtype=torch.float32))
    return env


def test_navigation_reward_is_coverage_minus_five_per_overlap():
    # Robots 0 and 1 overlap (0.2 m apart, radius 0.15); robot 2 is far away.
    env = placed("navigation", [[0.0, 0.0], [0.2, 0.0], [1.0, 1.0]], [[0.0, 0.3], [0.2, -0.4], [1.0, 0.5]])
    # closest robot to each landmark: 0 at 0.3, 1 at 0.4, 2 at 0.5
    coverage = -(0.3 + 0.4 + 0.5)
    assert env.scenario.team_reward()[0].tolist() == pytest.approx([coverage - 5, coverage - 5, coverage], abs=1e-6)


def test_navigation_coverage_counts_the_closest_robot_not_the_owner():
    env = placed("navigation", [[0.0, 0.0], [2.0, 0.0]], [[2.0, 0.1], [0.0, 0.2]])
    assert env.scenario.team_reward()[0].tolist() == pytest.approx([-0.3, -0.3], abs=1e-6)


def test_robotarium_navigation_reward_is_own_goal_distance_minus_five_per_overlap():
    env = placed("robotarium_navigation", [[0.0, 0.0], [0.15, 0.0], [1.0, 0.5]], [[0.0, 0.3], [0.55, 0.3], [1.0, 0.1]])
    assert env.scenario.team_reward()[0].tolist() == pytest.approx([-0.3 - 5, -0.5 - 5, -0.4], abs=1e-6)


def test_robotarium_navigation_pays_a_bonus_on_the_goal():
    env = placed("robotarium_navigation", [[0.0, 0.0], [1.0, 0.0]], [[0.07, 0.0], [1.0, 0.08]])
    assert env.scenario.team_reward()[0].tolist() == pytest.approx([-0.07 + 1.0, -0.08], abs=1e-6)


def test_robotarium_team_reward_gives_every_robot_the_teams_progress_and_its_own_overlaps():
    env = placed("robotarium_navigation_team", [[0.0, 0.0], [0.15, 0.0], [1.0, 0.5]],
                 [[0.0, 0.3], [0.55, 0.3], [1.0, 0.46]])
    progress = -0.3 - 0.5 + (-0.04 + 1.0)  # robot 2 is on its goal
    assert env.scenario.team_reward()[0].tolist() == pytest.approx([progress - 5, progress - 5, progress], abs=1e-6)


@pytest.mark.parametrize("scenario,pushed_apart", [("robotarium_navigation_team", True),
                                                   ("robotarium_navigation_team_no_contact", False),
                                                   ("robotarium_navigation_team_crossing_crowded", True),
                                                   ("robotarium_navigation_team_crossing_crowded_no_contact", False),
                                                   ("robotarium_navigation_team_crossing_crowded_bodies", False),
                                                   ("robotarium_navigation_team_crossing_crowded_gripping", False),
                                                   ("robotarium_navigation_team_crossing_crowded_disc_gripping", True)])
def test_overlapping_robots_at_rest_are_pushed_apart_only_where_robots_collide(scenario, pushed_apart):
    env = placed(scenario, [[0.0, 0.0], [0.15, 0.0]], [[0.0, 0.5], [0.15, 0.5]])
    for _ in range(5):
        step = env.step(torch.zeros(1, 2, 2))
    gap = float(step.states[0, 1, 0] - step.states[0, 0, 0])
    if pushed_apart:
        assert gap > 0.16, gap
    else:
        assert gap == pytest.approx(0.15, abs=1e-6) and bool(step.overlapping[0, 0, 1])


def test_robots_that_pass_through_each_other_still_pay_for_the_overlap():
    env = placed("robotarium_navigation_team_no_contact", [[0.0, 0.0], [0.15, 0.0]], [[0.0, 0.3], [0.15, 0.3]])
    progress = -0.3 - 0.3
    assert env.scenario.team_reward()[0].tolist() == pytest.approx([progress - 5, progress - 5], abs=1e-6)


def test_gternal_bodies_stop_a_robot_driven_into_another_at_the_bodies_not_the_safety_discs():
    """A robot pushed at full force into one at rest: where robots collide at the safety disc (0.22 m) it is held there;
    with the GTernal's bodies (0.11 m across) it closes to the bodies, never through them (VMAS's contacts are soft:
    the impact presses them a little closer); without contacts it passes through."""
    gaps = {}
    for scenario in ("robotarium_navigation_team_crossing_crowded", "robotarium_navigation_team_crossing_crowded_bodies",
                     "robotarium_navigation_team_crossing_crowded_no_contact"):
        env = placed(scenario, [[0.0, 0.0], [0.5, 0.0]], [[0.5, 0.5], [0.5, 0.3]])
        gaps[scenario] = []
        for _ in range(40):
            step = env.step(torch.tensor([[[1.0, 0.0], [0.0, 0.0]]]))
            gaps[scenario].append(float(step.states[0, 1, 0] - step.states[0, 0, 0]))
    safety_disc = gaps["robotarium_navigation_team_crossing_crowded"]
    bodies = gaps["robotarium_navigation_team_crossing_crowded_bodies"]
    assert min(safety_disc) > 0.17 and 0.2 < safety_disc[-1] < 0.23
    assert min(bodies) > 0.07 and 0.09 < bodies[-1] < 0.115
    assert gaps["robotarium_navigation_team_crossing_crowded_no_contact"][-1] < -0.5


def test_gternal_bodies_pay_for_the_safety_disc_not_the_body():
    env = placed("robotarium_navigation_team_crossing_crowded_bodies", [[0.0, 0.0], [0.15, 0.0]],
                 [[0.0, 0.3], [0.15, 0.3]])
    progress = -0.3 - 0.3  # 0.15 m apart: the bodies (0.11 m) do not touch, the 0.11 m-radius discs overlap
    assert env.scenario.team_reward()[0].tolist() == pytest.approx([progress - 5, progress - 5], abs=1e-6)
    assert bool(env.scenario.overlapping_pairs()[0, 0, 1])


def test_touching_robots_keep_only_their_moves_along_the_line_of_centres():
    """Robots 0 and 1 end the step touching (0.11 m apart along x, bodies 0.11 m across): their sideways moves and
    velocities are dropped, robot 0's move away kept; robot 2, touching no one, moves as VMAS moved it."""
    previous = torch.tensor([[[0.0, 0.0], [0.105, 0.0], [1.0, 0.0]]])
    moves = torch.tensor([[[-0.005, 0.02], [0.0, 0.02], [0.03, 0.04]]])
    velocities = torch.tensor([[[-0.1, 0.2], [0.0, 0.3], [0.3, 0.4]]])
    positions, kept = grip_contacts(previous, previous + moves, velocities, GTERNAL_BODY_RADIUS_M)
    assert (positions - previous).flatten().tolist() == pytest.approx([-0.005, 0, 0, 0, 0.03, 0.04], abs=1e-6)
    assert kept.flatten().tolist() == pytest.approx([-0.1, 0, 0, 0, 0.3, 0.4], abs=1e-6)


@pytest.mark.parametrize("scenario,gets_past", [("robotarium_navigation_team_crossing_crowded_bodies", True),
                                               ("robotarium_navigation_team_crossing_crowded_gripping", False),
                                               ("robotarium_navigation_team_crossing_crowded_disc_gripping", False)])
def test_a_robot_pushed_at_a_glance_into_one_at_rest_slides_past_it_only_where_contacts_do_not_grip(scenario,
                                                                                                   gets_past):
    """Robot 1 pushes at full force along x into robot 0, whose centre is 0.03 m to the side (benchmarks/
    push_give_way.py): VMAS's frictionless discs let it slide around in 4 s; gripping contacts hold it, as PyBullet's
    unicycles are held, and it never passes through."""
    env = placed(scenario, [[0.0, 0.03], [-0.3, 0.0]], [[0.0, 0.03], [1.0, 0.0]])
    for _ in range(40):
        step = env.step(torch.tensor([[[0.0, 0.0], [1.0, 0.0]]]))
        gap = float(torch.linalg.vector_norm(step.states[0, 0, :2] - step.states[0, 1, :2]))
        assert gap > 0.09
    assert (float(step.states[0, 1, 0]) > float(step.states[0, 0, 0])) == gets_past


def test_keep_apart_charges_sixty_per_metre_inside_a_quarter_metre_and_the_overlap_inside_the_discs():
    # 0 and 1 are 0.2 m apart (discs overlap), 1 and 2 0.23 m (no overlap, inside 0.25 m), 3 far from all.
    env = placed("robotarium_navigation_team_keep_apart", [[0.0, 0.0], [0.2, 0.0], [0.43, 0.0], [1.2, 0.6]],
                 [[0.0, 0.3], [0.2, 0.3], [0.43, 0.3], [1.2, 0.3]])
    progress = 4 * -0.3
    expected = [progress - 5 - 60 * 0.05, progress - 5 - 60 * (0.05 + 0.02), progress - 60 * 0.02, progress]
    assert env.scenario.team_reward()[0].tolist() == pytest.approx(expected, abs=1e-5)


def test_step_reward_is_the_reward_of_the_state_reached():
    env = placed("robotarium_navigation", [[0.0, 0.0], [1.0, 0.0]], [[0.5, 0.0], [1.0, 0.6]])
    step = env.step(torch.tensor([[[0.3, 0.0], [0.0, 0.0]]]))
    assert step.rewards[0].tolist() == pytest.approx([-(0.5 - 0.3 * POLICY_DT_S**2), -0.6], abs=1e-6)


def test_observation_is_the_policy_state_with_momentum():
    env = placed("robotarium_navigation", [[0.5, -0.2], [-0.5, 0.3]], [[1.0, 0.0], [0.0, 0.0]])
    step = env.step(torch.tensor([[[0.3, 0.0], [0.0, -0.3]]]))
    # one step from rest: v = dt u / m, q += dt v, with the policy's step of 3 Robotarium loops
    dt, u = POLICY_DT_S, 0.3
    expected = torch.tensor([[0.5 + dt * dt * u, -0.2, dt * u, 0.0, 1.0, 0.0], [-0.5, 0.3 - dt * dt * u, 0.0, -dt * u, 0.0, 0.0]])
    assert torch.allclose(step.states[0], expected, atol=1e-6)


def test_robotarium_terminal_speed_at_full_force_is_0_15_m_s():
    env = placed("robotarium_navigation", [[-1.4, 0.0]], [[1.0, 0.0]])
    speeds = []
    for _ in range(100):
        speeds.append(float(env.step(torch.tensor([[[0.375, 0.0]]])).states[0, 0, 2]))
    assert max(speeds) <= 0.15 + 1e-6
    assert speeds[-1] == pytest.approx(0.15, abs=1e-5)
    assert speeds[0] == pytest.approx(0.099 * 0.375, abs=1e-6)  # no hard cap at work: the damping limits the speed


def test_robotarium_walls_keep_robot_bodies_inside_the_arena():
    env = placed("robotarium_navigation", [[1.3, 0.0]], [[1.4, 0.0]])
    for _ in range(200):
        step = env.step(torch.tensor([[[0.375, 0.0]]]))
    assert float(step.states[0, 0, 0]) == pytest.approx(1.6 - 0.11, abs=1e-6)


def test_disc_graph_links_robots_strictly_within_r_comm():
    env = placed("robotarium_navigation", [[0.0, 0.0], [0.74, 0.0], [0.0, 0.76]], [[0.0, 0.3], [0.5, 0.0], [1.0, 0.1]])
    adjacency = env.observe().adjacency[0]
    assert adjacency.tolist() == [[True, True, False], [True, True, False], [False, False, True]]


def test_sampled_points_respect_the_minimum_separation_and_the_box():
    points = sample_separated(64, 16, (1.4, 0.7), 0.25, generator=torch.Generator().manual_seed(3))
    distance = torch.cdist(points, points) + torch.eye(16) * 10
    assert float(distance.min()) >= 0.25
    assert float(points[..., 0].abs().max()) <= 1.4 and float(points[..., 1].abs().max()) <= 0.7


def test_time_limit_is_a_truncation_and_every_environment_restarts():
    env = TeamEnv("navigation", n_robots=2, num_envs=3, seed=1, episode_steps=5)
    env.reset()
    flags = [env.step(torch.zeros(3, 2, 2)) for _ in range(5)]
    assert [bool(s.truncated.any()) for s in flags] == [False] * 4 + [True]
    assert not any(bool(s.terminated.any()) for s in flags)
    last = flags[-1]
    assert not torch.equal(last.states, last.next_start.states)
    assert float(last.next_start.states[..., 2:4].abs().max()) == 0.0  # restarted at rest
    assert math.isfinite(float(last.rewards.sum()))


def crossing_episodes(resets: int) -> list[bool]:
    """For each of ``resets`` resets of one environment of robotarium_navigation_team_crossing: whether every goal was
    its robot's start mirrored through the centre."""
    env = TeamEnv("robotarium_navigation_team_crossing", n_robots=4, num_envs=1, seed=3)
    mirrored = []
    for _ in range(resets):
        states = env.reset().states[0]
        mirrored.append(bool(torch.allclose(states[:, 4:6], -states[:, 0:2], atol=1e-6)))
    return mirrored


def test_crossing_mirrors_every_start_through_the_centre_in_about_half_the_episodes():
    mirrored = crossing_episodes(200)
    assert 70 <= sum(mirrored) <= 130, sum(mirrored)  # Binomial(200, 0.5): 5.6 sd either side


def test_crossing_keeps_the_goals_in_the_arena_and_apart():
    env = TeamEnv("robotarium_navigation_team_crossing_keep_apart", n_robots=4, num_envs=64, seed=4)
    goals = env.reset().states[..., 4:6]
    assert bool((goals.abs() <= torch.tensor([1.4, 0.7]) + 1e-6).all())
    gaps = torch.cdist(goals, goals) + torch.eye(4) * 10
    assert float(gaps.min()) >= 0.25 - 1e-6


def test_crowded_goals_lie_as_densely_as_sixteen_robots_goals_in_about_two_fifths_of_the_episodes():
    env = TeamEnv("robotarium_navigation_team_crossing_crowded", n_robots=4, num_envs=400, seed=5)
    states = env.reset().states
    starts, goals = states[..., 0:2], states[..., 4:6]
    mirrored = torch.isclose(goals, -starts, atol=1e-6).all(dim=-1).all(dim=-1)
    spread = goals.amax(dim=1) - goals.amin(dim=1)  # (B, 2): the goals' bounding box
    crowded = (spread <= torch.tensor([1.4, 0.7]) + 1e-6).all(dim=-1) & ~mirrored
    assert 125 <= int(crowded.sum()) <= 205, int(crowded.sum())  # 0.4 of 400 (sd 10), and about 3 % of the uniform ones
    assert 80 <= int(mirrored.sum()) <= 160, int(mirrored.sum())  # 0.3 of 400
    assert bool((goals.abs() <= torch.tensor([1.4, 0.7]) + 1e-6).all())
    assert float((torch.cdist(goals, goals) + torch.eye(4) * 10).min()) >= 0.25 - 1e-6


def test_a_robot_observed_by_its_driven_point_is_on_its_goal_only_within_the_reach_that_keeps_its_centre_there():
    starts, goals = [[0.0, 0.0], [1.0, 0.5]], [[0.02, 0.0], [1.0, 0.46]]  # 0.02 m and 0.04 m off
    plain, point = (placed(name, starts, goals) for name in ("robotarium_navigation_team_crossing_crowded",
                                                              "robotarium_navigation_team_crossing_crowded_point"))
    assert plain.scenario.reached_goal()[0].tolist() == [True, True]
    assert point.scenario.reached_goal()[0].tolist() == [True, False]
    progress = -0.02 - 0.04 + 1.0
    assert point.scenario.team_reward()[0].tolist() == pytest.approx([progress, progress], abs=1e-6)


def test_gripping_discs_hold_a_robot_pushed_at_a_glance_where_the_certificate_would_about_0_22_m_and_charge_it():
    """As the glancing push above with the whole 0.11 m-radius discs gripping: robot 1 is held at the discs' touch, not
    the bodies', and pays the overlap every step it presses."""
    env = placed("robotarium_navigation_team_crossing_crowded_disc_gripping", [[0.0, 0.03], [-0.4, 0.0]],
                 [[0.0, 0.03], [1.0, 0.0]])
    gaps = []
    for _ in range(40):
        step = env.step(torch.tensor([[[0.0, 0.0], [1.0, 0.0]]]))
        gaps.append(float(torch.linalg.vector_norm(step.states[0, 0, :2] - step.states[0, 1, :2])))
    assert min(gaps) > 0.17 and gaps[-1] < 0.23
    assert float(step.states[0, 1, 0]) < float(step.states[0, 0, 0])
    assert bool(env.scenario.overlapping_pairs()[0, 0, 1])


def test_a_neighbour_in_the_way_rests_on_its_goal_on_another_robots_path_in_about_three_tenths_of_the_episodes():
    env = TeamEnv("robotarium_navigation_team_crossing_crowded_disc_gripping_in_the_way", n_robots=4, num_envs=1000,
                  seed=5)
    states = env.reset().states
    starts, goals = states[..., 0:2], states[..., 4:6]
    resting = torch.isclose(starts[:, 0], goals[:, 0], atol=1e-6).all(dim=-1)
    assert 240 <= int(resting.sum()) <= 340, int(resting.sum())  # about 0.29 of 1000 (sd 14)
    path = goals[resting, 1] - starts[resting, 1]
    length = torch.linalg.vector_norm(path, dim=-1)
    offset = starts[resting, 0] - starts[resting, 1]
    along = (offset * path).sum(dim=-1) / length.square()
    sideways = (offset[:, 0] * path[:, 1] - offset[:, 1] * path[:, 0]).abs() / length
    assert float(length.min()) >= 1.0 and float(sideways.max()) <= 0.05 + 1e-6
    assert 0.3 - 1e-6 <= float(along.min()) and float(along.max()) <= 0.7 + 1e-6
    assert float((torch.cdist(starts, starts) + torch.eye(4) * 10).min()) >= 0.3 - 1e-6
    assert float((torch.cdist(goals, goals) + torch.eye(4) * 10).min()) >= 0.25 - 1e-6
    assert bool((goals.abs() <= torch.tensor([1.4, 0.7]) + 1e-6).all())


def test_a_neighbour_in_the_way_leaves_the_parents_draw_of_the_other_robots_unchanged():
    """The parent's random draws come first and in the same order, so at the first reset robots 1-3 start and aim where
    crossing_crowded_disc_gripping's same seed puts them."""
    parent, child = (TeamEnv(name, n_robots=4, num_envs=200, seed=7).scenario.team_state()
                     for name in ("robotarium_navigation_team_crossing_crowded_disc_gripping",
                                  "robotarium_navigation_team_crossing_crowded_disc_gripping_in_the_way"))
    assert torch.equal(parent[:, 1:], child[:, 1:])
    moved = ~torch.isclose(parent[:, 0], child[:, 0]).all(dim=-1)
    assert int(moved.sum()) > 20


def swapping_episodes(states: torch.Tensor, n: int) -> torch.Tensor:
    """(B,) bool: every robot starts on one circle about the midpoint of all the starts and goals, evenly spaced, and
    aims at the point opposite."""
    starts, goals = states[..., 0:2], states[..., 4:6]
    centre = starts.mean(dim=1, keepdim=True)
    radii = torch.linalg.vector_norm(starts - centre, dim=-1)
    angles = torch.sort(torch.atan2(*(starts - centre).unbind(-1)[::-1]), dim=-1).values
    gaps = torch.diff(angles, dim=-1)
    opposite = torch.isclose(goals, 2 * centre - starts, atol=1e-5).all(dim=-1).all(dim=-1)
    return opposite & torch.isclose(radii, radii[:, :1], atol=1e-5).all(dim=-1) & torch.isclose(
        gaps, torch.full_like(gaps, 2 * math.pi / n), atol=1e-4).all(dim=-1)


@pytest.mark.parametrize("n", [4, 8])
def test_a_swap_starts_the_whole_team_on_a_circle_aiming_across_it_in_about_three_tenths_of_the_episodes(n):
    env = TeamEnv("robotarium_navigation_team_crossing_crowded_disc_gripping_swap", n_robots=n, num_envs=1000, seed=5)
    states = env.reset().states
    swapping = swapping_episodes(states, n)
    assert 250 <= int(swapping.sum()) <= 350, int(swapping.sum())  # 0.3 of 1000 (sd 14.5)
    starts, goals = states[swapping, :, 0:2], states[swapping, :, 4:6]
    radius = torch.linalg.vector_norm(starts[:, 0] - starts.mean(dim=1), dim=-1)
    assert 0.4 - 1e-5 <= float(radius.min()) and float(radius.max()) <= 0.6 + 1e-5
    everything = states[..., [0, 1, 4, 5]].reshape(1000, n, 2, 2).transpose(1, 2).reshape(-1, n, 2)
    assert bool((everything.abs() <= torch.tensor([1.4, 0.7]) + 1e-5).all())
    assert float((torch.cdist(starts, starts) + torch.eye(n) * 10).min()) >= 0.3 - 1e-5
    assert float((torch.cdist(goals, goals) + torch.eye(n) * 10).min()) >= 0.25 - 1e-5


def test_the_swap_in_the_way_scenario_rests_a_robot_near_the_centre_of_about_a_third_of_its_swaps():
    n = 4
    env = TeamEnv("robotarium_navigation_team_crossing_crowded_disc_gripping_swap_in_the_way", n_robots=n, num_envs=4000,
                  seed=5)
    states = env.reset().states
    starts, goals = states[..., 0:2], states[..., 4:6]
    resting = torch.isclose(starts[:, 0], goals[:, 0]).all(dim=-1)
    others = states[:, 1:]
    centre = (others[..., 0:2] + others[..., 4:6]).mean(dim=1) / 2
    radii = torch.linalg.vector_norm(others[..., 0:2] - centre[:, None], dim=-1)
    opposite = torch.isclose(others[..., 4:6], 2 * centre[:, None] - others[..., 0:2], atol=1e-5).all(dim=-1).all(dim=-1)
    amid = resting & opposite & torch.isclose(radii, radii[:, :1], atol=1e-5).all(dim=-1)
    whole = swapping_episodes(states, n)
    assert 700 <= int(whole.sum()) <= 900, int(whole.sum())  # 0.3 x (1/2 + 1/2 x 0.3) of 4000 = 780 (sd 25)
    assert 330 <= int(amid.sum()) <= 510, int(amid.sum())  # 0.3 x 1/2 x 0.7 of 4000 = 420 (sd 19)
    assert float(radii[amid].min()) >= 0.5 - 1e-5  # robot 1's path is a diameter, at least in_the_way_path_m
    from_centre = torch.linalg.vector_norm(starts[amid, 0] - centre[amid], dim=-1)
    assert float(from_centre.max()) <= 0.4 * 0.6 + 0.05 + 1e-5  # 0.3-0.7 of the way along a diameter of at most 1.2 m
    assert int((resting & ~amid).sum()) > 600  # the in-the-way draw on the parent's episodes stays


@pytest.mark.parametrize("scenario,slides", [("robotarium_navigation_team_crossing_crowded_disc_gripping_swap_in_the_way", True),
                                            ("robotarium_navigation_team_crossing_crowded_disc_gripping_swap_in_the_way_walls",
                                             False)])
def test_a_robot_pressed_into_a_wall_at_a_slant_slides_along_it_only_where_walls_do_not_grip(scenario, slides):
    """A robot driven down and to the right into the arena's bottom wall (y = -0.89 m, the centre's bound): VMAS's
    clamp lets it slide to the right along the wall; gripping walls hold it, as the deployed arena holds a GTernal
    pressed into it at a slant (agents/unsettled.py, stuck at a wall)."""
    env = placed(scenario, [[-0.5, -0.85], [1.0, 0.5]], [[1.2, -0.4], [1.0, 0.5]])
    for _ in range(20):
        step = env.step(torch.tensor([[[0.5, -1.0], [0.0, 0.0]]]))
    x, y = float(step.states[0, 0, 0]), float(step.states[0, 0, 1])
    assert y == pytest.approx(-0.89, abs=1e-5)
    assert (x > -0.3) == slides, x


def test_a_robot_at_a_gripping_wall_leaves_it_when_it_drives_away():
    env = placed("robotarium_navigation_team_crossing_crowded_disc_gripping_swap_in_the_way_walls",
                 [[-0.5, -0.85], [1.0, 0.5]], [[1.2, -0.4], [1.0, 0.5]])
    for _ in range(10):
        step = env.step(torch.tensor([[[0.5, -1.0], [0.0, 0.0]]]))
    held_x = float(step.states[0, 0, 0])
    for _ in range(20):
        step = env.step(torch.tensor([[[1.0, 1.0], [0.0, 0.0]]]))
    assert float(step.states[0, 0, 1]) > -0.8 and float(step.states[0, 0, 0]) > held_x + 0.1


def test_walls_grip_only_the_robot_that_presses_into_them():
    from world.scenarios.robotarium_navigation_native import grip_walls
    previous = torch.tensor([[[1.49, 0.0], [1.49, 0.2], [0.0, 0.0]]])
    positions = torch.tensor([[[1.49, 0.05], [1.48, 0.25], [0.02, 0.03]]])
    velocities = torch.tensor([[[0.1, 0.5], [-0.1, 0.5], [0.2, 0.3]]])
    kept, kept_velocities = grip_walls(previous, positions, velocities, (1.49, 0.89))
    assert kept.flatten().tolist() == pytest.approx([1.49, 0.0, 1.48, 0.25, 0.02, 0.03], abs=1e-6)
    assert kept_velocities.flatten().tolist() == pytest.approx([0.1, 0.0, -0.1, 0.5, 0.2, 0.3], abs=1e-6)

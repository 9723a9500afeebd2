"""Evaluation of a policy on a scenario: the figures ``phmarl eval`` and training report.

Per episode, with the deterministic (mean) action and the scenario's time limit:

- R-bar = (1/n) sum_t sum_i r^i_t, the averaged cumulative reward of the paper (Sec. VI-C);
- success: the fraction of robots on their goal at the end (for navigation: within 0.075 m of their
  own goal, ``world.scenarios.team_scenario.GOAL_REACHED_M``); None for tasks without goals;
- collisions: contacts begun, i.e. robot pairs whose bodies overlap at a step and did not at the
  step before (an episode-long push counts once);
- overlap pair-steps: pairs whose bodies overlap, summed over the steps (what the paper's -5 per overlap charges);
  of them, those of pairs whose goals lie nearer than two robot radii, which a controller that settles on its goal
  cannot avoid (None for tasks without goals);
- the mean final distance of a robot to its goal (m), None for tasks without goals;
- time to goal (s of the scenario's time): per robot, the end of the first step after which it stays on its goal to the
  episode's end, as the co-simulation counts it (agents/metrics.py); the mean is censored at the episode's length (a
  robot that never settles counts the whole episode) and the censored robots are counted beside it. None for tasks
  without goals, and for episodes that can end early (a terminal state restarts the episode mid-evaluation).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch

import numpy as np

from controllers.actor import SquashedGaussianActor
from training.team_env import TeamEnv
from world.accounting import settled_steps

RBAR_DEFINITION = "R-bar = (1/n) sum_t sum_i r_i: the team's cumulative reward per robot over one episode"


@dataclass
class EvaluationResult:
    scenario: str
    robots: int
    episodes: int
    episode_steps: int
    rbar_mean: float
    rbar_std: float
    success_rate: float | None
    """Fraction of robots (over all episodes) on their goal at the end."""
    team_success_rate: float | None
    """Fraction of episodes in which every robot ended on its goal."""
    collisions: float
    """Contacts begun per episode (mean)."""
    final_distance_mean_m: float | None
    overlap_pair_steps: float = 0.0
    """Overlapping pairs summed over the steps, per episode (mean)."""
    rbar_episodes: list[float] | None = None
    """R-bar of each episode."""
    time_to_goal_mean_s: float | None = None
    """Mean over robots and episodes, censored at the episode's length (s of the scenario's time)."""
    time_to_goal_censored: float | None = None
    """Fraction of robots that never settled on their goal."""
    overlap_pair_steps_goals_overlapping: float | None = None
    """Of ``overlap_pair_steps``, those of pairs whose goals lie nearer than two robot radii (per episode, mean)."""

    def as_dict(self) -> dict:
        return asdict(self)


def evaluate(actor: SquashedGaussianActor, scenario: str, n_robots: int, episodes: int, seed: int,
             episode_steps: int | None = None, r_comm_m: float | None = None,
             mask_neighbours: bool = False) -> EvaluationResult:
    """Run ``episodes`` episodes at once (one VMAS environment each) with the mean action.

    ``mask_neighbours``: every robot's neighbourhood is itself alone (the same weights with every neighbour masked out
    of R, J and H), to show what the policy's inter-robot terms do.

    The global torch RNG is left as it was (VMAS seeds it when the environments are made).
    """
    with torch.random.fork_rng():
        env = TeamEnv(scenario, n_robots, episodes, seed=seed, episode_steps=episode_steps, r_comm_m=r_comm_m)
        start = env.reset()
        states, adjacency = start.states, start.adjacency
        returns = torch.zeros(episodes)
        contacts = torch.zeros(episodes)
        overlaps = torch.zeros(episodes)
        overlaps_goals_overlapping = torch.zeros(episodes)
        previous = torch.zeros(episodes, n_robots, n_robots, dtype=torch.bool)
        within, ended_early = [], False
        has_goals = hasattr(env.scenario, "goals_overlapping_pairs")
        for _ in range(env.episode_steps):
            if mask_neighbours:
                adjacency = torch.eye(n_robots, dtype=torch.bool).expand_as(adjacency)
            with torch.no_grad():
                weights = next(actor.parameters(), states)  # a classical baseline has no weights: run as given
                action = actor(states.to(device=weights.device, dtype=weights.dtype), adjacency.to(weights.device),
                               deterministic=True).action.cpu()
            # the step's goals, before the step can reset them
            goals_overlapping = env.scenario.goals_overlapping_pairs() if has_goals else None
            step = env.step(action)
            returns += step.rewards.sum(dim=-1)
            contacts += (step.overlapping & ~previous).sum(dim=(-1, -2)).to(contacts.dtype) / 2
            overlaps += step.overlapping.sum(dim=(-1, -2)).to(overlaps.dtype) / 2
            if goals_overlapping is not None:
                overlaps_goals_overlapping += (step.overlapping & goals_overlapping).sum(dim=(-1, -2)).to(
                    overlaps.dtype) / 2
            previous = step.overlapping
            ended_early |= bool(step.terminated.any())
            if step.reached_goal is not None:
                within.append(step.reached_goal.numpy())
            final = step
            states, adjacency = step.next_start.states, step.next_start.adjacency
    rbar = returns / n_robots
    reached, distances = final.reached_goal, final.goal_distances_m
    time_to_goal, censored = None, None
    if within and not ended_early:
        settled = settled_steps(np.stack(within))
        dt_s = env.scenario.robot_model.dt_s
        time_to_goal = float(np.where(settled < 0, len(within), settled + 1).mean() * dt_s)
        censored = float((settled < 0).mean())
    return EvaluationResult(
        scenario=scenario, robots=n_robots, episodes=episodes, episode_steps=env.episode_steps,
        rbar_mean=float(rbar.mean()), rbar_std=float(rbar.std(unbiased=False)),
        success_rate=None if reached is None else float(reached.float().mean()),
        team_success_rate=None if reached is None else float(reached.all(dim=-1).float().mean()),
        collisions=float(contacts.mean()), final_distance_mean_m=None if distances is None else float(distances.mean()),
        overlap_pair_steps=float(overlaps.mean()), rbar_episodes=rbar.tolist(), time_to_goal_mean_s=time_to_goal,
        time_to_goal_censored=censored,
        overlap_pair_steps_goals_overlapping=float(overlaps_goals_overlapping.mean()) if has_goals else None)

"""Evaluation of a policy on a scenario: the figures ``phmarl eval`` and training report.

Per episode, with the deterministic (mean) action and the scenario's time limit:

- R-bar = (1/n) sum_t sum_i r^i_t, the averaged cumulative reward of the paper (Sec. VI-C);
- success: the fraction of robots on their goal at the end (for navigation: within 0.075 m of their
  own goal, ``world.scenarios.team_scenario.GOAL_REACHED_M``); None for tasks without goals;
- collisions: contacts begun, i.e. robot pairs whose bodies overlap at a step and did not at the
  step before (an episode-long push counts once);
- overlap pair-steps: pairs whose bodies overlap, summed over the steps (what the paper's -5 per overlap charges);
- the mean final distance of a robot to its goal (m), None for tasks without goals.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch

from controllers.actor import SquashedGaussianActor
from training.team_env import TeamEnv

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
        previous = torch.zeros(episodes, n_robots, n_robots, dtype=torch.bool)
        for _ in range(env.episode_steps):
            if mask_neighbours:
                adjacency = torch.eye(n_robots, dtype=torch.bool).expand_as(adjacency)
            with torch.no_grad():
                weights = next(actor.parameters(), states)  # a classical baseline has no weights: run as given
                action = actor(states.to(device=weights.device, dtype=weights.dtype), adjacency.to(weights.device),
                               deterministic=True).action.cpu()
            step = env.step(action)
            returns += step.rewards.sum(dim=-1)
            contacts += (step.overlapping & ~previous).sum(dim=(-1, -2)).to(contacts.dtype) / 2
            overlaps += step.overlapping.sum(dim=(-1, -2)).to(overlaps.dtype) / 2
            previous = step.overlapping
            final = step
            states, adjacency = step.next_start.states, step.next_start.adjacency
    rbar = returns / n_robots
    reached, distances = final.reached_goal, final.goal_distances_m
    return EvaluationResult(
        scenario=scenario, robots=n_robots, episodes=episodes, episode_steps=env.episode_steps,
        rbar_mean=float(rbar.mean()), rbar_std=float(rbar.std(unbiased=False)),
        success_rate=None if reached is None else float(reached.float().mean()),
        team_success_rate=None if reached is None else float(reached.all(dim=-1).float().mean()),
        collisions=float(contacts.mean()), final_distance_mean_m=None if distances is None else float(distances.mean()),
        overlap_pair_steps=float(overlaps.mean()), rbar_episodes=rbar.tolist())


"""A scenario's VMAS environments seen as one team per environment: what the trainer and evaluator step.

    env = TeamEnv("robotarium_navigation", n_robots=4, num_envs=96, seed=0)
    batch = env.reset()                      # states (B, n, d), adjacency (B, n, n)
    step = env.step(actions)                 # actions (B, n, 2) in newtons

Time limits are truncations, never terminal states: ``step.truncated`` marks environments whose
episode hit ``episode_steps``; ``step.terminated`` marks the scenario's own terminal states. Both
transitions are returned with the state they reached; the environments that ended are then reset
(all at once with VMAS's batched reset when every environment ended together, which is the usual
case, since episodes run in lockstep) and ``step.next_start`` holds the states the next step starts
from. The interaction graph is the r_comm disc graph of the positions (the paper's 1-hop graph).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import vmas

from controllers.neighbourhood import adjacency_from_positions
from training.unicycle_drive import open_scenario
from world.scenarios import SCENARIOS
from world.scenarios.team_scenario import TeamScenario


@dataclass
class TeamBatch:
    states: torch.Tensor  # (B, n, d)
    adjacency: torch.Tensor  # (B, n, n) bool


@dataclass
class TeamStep:
    states: torch.Tensor  # (B, n, d): the state each environment reached
    adjacency: torch.Tensor
    rewards: torch.Tensor  # (B, n): r^i of the step
    terminated: torch.Tensor  # (B,) bool
    truncated: torch.Tensor  # (B,) bool
    overlapping: torch.Tensor  # (B, n, n) bool: robot bodies that overlap after the step
    goal_distances_m: torch.Tensor | None  # (B, n) after the step; None for tasks without goals
    reached_goal: torch.Tensor | None  # (B, n) bool after the step
    next_start: TeamBatch  # where the next step starts (reset environments included)


class TeamEnv:
    def __init__(self, scenario: str, n_robots: int, num_envs: int, seed: int, episode_steps: int | None = None,
                 r_comm_m: float | None = None):
        if scenario not in SCENARIOS:
            raise ValueError(f"scenario: {scenario!r} is not one of {', '.join(map(repr, sorted(SCENARIOS)))}")
        self.scenario_name = scenario
        self.scenario: TeamScenario = open_scenario(scenario, seed=seed)
        self.n_robots, self.num_envs = n_robots, num_envs
        self.episode_steps = episode_steps or self.scenario.episode_steps
        self.env = vmas.make_env(scenario=self.scenario, num_envs=num_envs, device="cpu", continuous_actions=True,
                                 seed=seed, clamp_actions=True, n_agents=n_robots)
        self.elapsed = torch.zeros(num_envs, dtype=torch.long)
        self.r_comm_m = self.scenario.r_comm_m if r_comm_m is None else r_comm_m
        """The interaction graph's radius: the scenario's, or a deployment's (evaluation)."""

    def observe(self) -> TeamBatch:
        states = self.scenario.current_team_state()
        return TeamBatch(states=states, adjacency=adjacency_from_positions(states[..., 0:2], self.r_comm_m))

    def reset(self) -> TeamBatch:
        self.env.reset()
        self.elapsed.zero_()
        return self.observe()

    def place(self, starts_m: torch.Tensor, goals_m: torch.Tensor) -> TeamBatch:
        """Start every environment from given positions (at rest) and goals, (B, n, 2) each (goal scenarios)."""
        self.env.reset()
        self.scenario.place(starts_m, goals_m)
        self.elapsed.zero_()
        return self.observe()

    def step(self, actions: torch.Tensor) -> TeamStep:
        if actions.shape != (self.num_envs, self.n_robots, 2):
            raise ValueError(f"actions must have shape ({self.num_envs}, {self.n_robots}, 2), got {tuple(actions.shape)}")
        _, rewards, terminated, _ = self.env.step(list(actions.detach().to(device="cpu", dtype=torch.float32).unbind(dim=1)))
        self.elapsed += 1
        reached = self.observe()
        truncated = (self.elapsed >= self.episode_steps) & ~terminated
        overlapping = self.scenario.overlapping_pairs()
        distances, reached_goal = self.scenario.goal_distances_m(), self.scenario.reached_goal()
        ended = terminated | truncated
        if ended.all():
            next_start = self.reset()
        elif ended.any():
            for index in ended.nonzero().flatten().tolist():
                self.env.reset_at(index)
                self.elapsed[index] = 0
            next_start = self.observe()
        else:
            next_start = reached
        return TeamStep(states=reached.states, adjacency=reached.adjacency, rewards=torch.stack(rewards, dim=1),
                        terminated=terminated.clone(), truncated=truncated, overlapping=overlapping,
                        goal_distances_m=distances, reached_goal=reached_goal, next_start=next_start)

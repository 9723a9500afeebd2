"""What every training scenario offers the trainer and the evaluator, beside VMAS's own hooks.

A scenario is a VMAS ``BaseScenario`` subclass (one file each) that also derives from
:class:`TeamScenario` and so provides, batched over environments:

- ``team_state()``: (B, n, 6 + n_extra), robot i's row ``x^i = [q^i, p^i, g^i, c^i]`` in the layout of
  ``controllers/architecture.py`` (what the goal g and the context c mean is the scenario's to say);
- ``team_reward()``: (B, n) the per-robot reward of the step just taken (computed once per step,
  in VMAS's ``post_step``, and handed to VMAS robot by robot);
- ``overlapping_pairs()``: (B, n, n) robots whose bodies overlap;
- ``goal_distances_m()`` and ``reached_goal()``: (B, n) or None when the task has no goal;
- ``robot_model``, ``r_comm_m``, ``n_extra`` and ``episode_steps`` as class attributes;
- ``unicycle_time_scale``: None, or the time scale of a deployment whose unicycles the robots move as, through a
  :class:`RobotDrive` attached to it (training/unicycle_drive.py, which training.team_env.TeamEnv attaches; the world
  never imports controllers).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import torch
from vmas.simulator.core import Agent

from world.gternal import GOAL_REACHED_M  # the one definition of "on its goal": 0.075 m


@dataclass(frozen=True)
class RobotModel:
    """The damped double integrator a scenario's robots follow (VMAS's semi-implicit Euler step).

    v <- (1 - drag_per_step) v + dt_s u / mass_kg, then |v| capped at max_speed_m_s (if set), then
    q <- q + dt_s v. The policy's architecture takes the same numbers (controllers/dynamics.py).
    """

    dt_s: float = 0.1
    drag_per_step: float = 0.25
    mass_kg: float = 1.0
    max_speed_m_s: float | None = None
    u_range_n: float = 1.0


class RobotDrive(Protocol):
    """What moves a scenario's robots after VMAS's step, in place of its double integrator."""

    def reset(self, scenario: TeamScenario, env_index: int | None) -> None: ...

    def after_step(self, scenario: TeamScenario) -> None: ...


class TeamScenario:
    robot_model = RobotModel()
    r_comm_m = 0.45
    n_extra = 0
    episode_steps = 400
    """Steps per episode (the time limit: a truncation, never a terminal state)."""
    on_goal_radius_m = GOAL_REACHED_M
    """A robot within this of its own goal is on it: for success and, where a reward pays for it, the bonus."""
    unicycle_time_scale: float | None = None
    """None: the robots are VMAS's double integrators. A time scale: they are unicycles driven as a policy deployed
    with it drives them, moved by ``drive`` after every step (the scenario refuses to step without one)."""
    drive: RobotDrive | None = None

    @property
    def team(self) -> list[Agent]:
        """The robots the policy drives (VMAS's policy agents; scripted adversaries are not in it)."""
        return self.world.policy_agents

    def positions(self) -> torch.Tensor:
        return torch.stack([a.state.pos for a in self.team], dim=1)

    def velocities(self) -> torch.Tensor:
        return torch.stack([a.state.vel for a in self.team], dim=1)

    def team_state(self) -> torch.Tensor:
        raise NotImplementedError

    def team_reward(self) -> torch.Tensor:
        raise NotImplementedError

    def goal_distances_m(self) -> torch.Tensor | None:
        return None

    def reached_goal(self) -> torch.Tensor | None:
        distances = self.goal_distances_m()
        return None if distances is None else distances < self.on_goal_radius_m

    def pair_distances_m(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, n, n) distances between robot centres (exactly symmetric), and the (n, n) bool diagonal."""
        positions = self.positions()
        distance = torch.cdist(positions, positions, compute_mode="donot_use_mm_for_euclid_dist")
        return distance, torch.eye(positions.shape[1], dtype=torch.bool, device=positions.device)

    def overlapping_pairs(self) -> torch.Tensor:
        """(B, n, n) bool: robot discs overlap (centres closer than the sum of radii), diagonal False."""
        distance, eye = self.pair_distances_m()
        radii = torch.tensor([a.shape.radius for a in self.team], device=distance.device)
        return (distance < radii[:, None] + radii[None, :]) & ~eye

    def robot_index(self, agent: Agent) -> int:
        return self.team.index(agent)

    def current_team_state(self) -> torch.Tensor:
        """team_state() computed once per step or reset (VMAS asks for each robot's row separately)."""
        if getattr(self, "_team_state", None) is None:
            self._team_state = self.team_state()
        return self._team_state

    # VMAS hooks shared by every scenario -----------------------------------------------------
    def env_make_world(self, batch_dim: int, device: torch.device, **kwargs):
        world = super().env_make_world(batch_dim, device, **kwargs)
        self.step_rewards = torch.zeros(batch_dim, len(world.policy_agents), device=device)
        return world

    def env_reset_world_at(self, env_index: int | None) -> None:
        self._team_state = None
        super().env_reset_world_at(env_index)
        if self.drive is not None:
            self.drive.reset(self, env_index)

    def post_step(self) -> None:
        if self.drive is not None:
            self.drive.after_step(self)
        elif self.unicycle_time_scale is not None:
            raise RuntimeError(f"{type(self).__name__} moves its robots as unicycles: give it their drive, "
                               "training.unicycle_drive.UnicycleDrive (open_scenario and training.team_env.TeamEnv attach it)")
        self._team_state = None
        self.step_rewards = self.team_reward()

    def reward(self, agent: Agent) -> torch.Tensor:
        return self.step_rewards[:, self.robot_index(agent)]

    def observation(self, agent: Agent) -> torch.Tensor:
        return self.current_team_state()[:, self.robot_index(agent)]

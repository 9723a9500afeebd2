"""Scenarios of n disc robots with one goal each: the navigation family.

Robot i's state is ``x^i = [q^i, p^i, g^i]`` with g^i its own goal marker (no extra context). This
base owns the world (dt, drag, bounds and robots from the class attributes), the sampling of
starts and goals in a box with a minimum separation (vectorised over environments, a loop over
robots only) and explicit placement; subclasses set the numbers and the reward.
"""

from __future__ import annotations

import torch
from vmas.simulator.core import Agent, Landmark, Sphere, World
from vmas.simulator.scenario import BaseScenario
from vmas.simulator.utils import Color

from world.scenarios.team_scenario import RobotModel, TeamScenario

MAX_PLACEMENT_TRIES = 200


def discs_overlapping(centres_m: torch.Tensor, radius_m: float) -> torch.Tensor:
    """(B, n, n) bool: discs of ``radius_m`` about the (B, n, 2) centres overlap (distances exactly symmetric), diagonal
    False."""
    distance = torch.cdist(centres_m, centres_m, compute_mode="donot_use_mm_for_euclid_dist")
    return (distance < 2 * radius_m) & ~torch.eye(centres_m.shape[1], dtype=torch.bool, device=centres_m.device)


def sample_separated(batch: int, n_points: int, half_extent_m: tuple[float, float], min_separation_m: float,
                     generator: torch.Generator | None = None, avoid: torch.Tensor | None = None) -> torch.Tensor:
    """(batch, n, 2) points uniform in [-hx, hx] x [-hy, hy], pairwise at least ``min_separation_m`` apart.

    Robots are placed one after the other; a robot too close to those already placed (or to ``avoid``,
    (batch, m, 2)) is redrawn in the environments where it is, up to MAX_PLACEMENT_TRIES times.
    """
    extent = torch.tensor(half_extent_m)
    placed = torch.empty(batch, 0, 2)
    others = avoid if avoid is not None else torch.empty(batch, 0, 2)
    for _ in range(n_points):
        candidate = (torch.rand(batch, 2, generator=generator) * 2 - 1) * extent
        existing = torch.cat([others, placed], dim=1)
        for _ in range(MAX_PLACEMENT_TRIES):
            if existing.shape[1] == 0:
                break
            too_close = (torch.linalg.vector_norm(existing - candidate[:, None], dim=-1) < min_separation_m).any(dim=1)
            if not too_close.any():
                break
            redraw = (torch.rand(int(too_close.sum()), 2, generator=generator) * 2 - 1) * extent
            candidate[too_close] = redraw
        else:
            raise ValueError(f"cannot place {n_points} points {min_separation_m} m apart in +/-{half_extent_m} m")
        placed = torch.cat([placed, candidate[:, None]], dim=1)
    return placed


class GoalTeamScenario(TeamScenario, BaseScenario):
    """n disc robots, each with its own goal marker; see the module docstring."""

    robot_model = RobotModel()
    robot_radius_m = 0.15
    start_half_extent_m: tuple[float, float] = (1.0, 1.0)
    goal_half_extent_m: tuple[float, float] = (1.0, 1.0)
    start_separation_m = 0.0
    goal_separation_m = 0.0
    world_semidims_m: tuple[float | None, float | None] = (None, None)
    robots_collide = True
    """VMAS's contact forces between robots; False: robots pass through each other, and only the reward's
    overlap penalty keeps them apart (what a policy must do alone where real bodies are smaller than its discs)."""
    body_radius_m: float | None = None
    """The radius of the discs VMAS's contacts act on, where it is smaller than ``robot_radius_m``, the disc the overlap
    penalty charges and the evaluation counts (None: the same disc)."""

    def make_world(self, batch_dim: int, device: torch.device, **kwargs) -> World:
        n_robots = kwargs.pop("n_agents", 4)
        if kwargs:
            raise ValueError(f"{type(self).__name__}: unknown scenario options {sorted(kwargs)}")
        model = self.robot_model
        world = World(batch_dim=batch_dim, device=device, dt=model.dt_s, drag=model.drag_per_step,
                      x_semidim=self.world_semidims_m[0], y_semidim=self.world_semidims_m[1])
        for i in range(n_robots):
            body = Sphere(radius=self.robot_radius_m if self.body_radius_m is None else self.body_radius_m)
            world.add_agent(Agent(name=f"robot_{i}", collide=self.robots_collide, shape=body,
                                  mass=model.mass_kg, max_speed=model.max_speed_m_s, u_range=model.u_range_n,
                                  color=Color.BLUE))
        for i in range(n_robots):
            world.add_landmark(Landmark(name=f"goal_{i}", collide=False, shape=Sphere(radius=0.05), color=Color.BLACK))
        return world

    def overlapping_pairs(self) -> torch.Tensor:
        """(B, n, n) bool: the robots' ``robot_radius_m`` discs overlap (whatever their bodies), diagonal False."""
        return discs_overlapping(self.positions(), self.robot_radius_m)

    def goals_overlapping_pairs(self) -> torch.Tensor:
        """(B, n, n) bool: robots whose discs would overlap were both on their goals, diagonal False."""
        return discs_overlapping(self.goals(), self.robot_radius_m)

    # ----- placement -------------------------------------------------------------------------
    def reset_world_at(self, env_index: int | None = None) -> None:
        batch = self.world.batch_dim if env_index is None else 1
        starts, goals = self.sample_starts_and_goals(batch, len(self.world.agents))
        for i, (robot, goal) in enumerate(zip(self.world.agents, self.world.landmarks)):
            robot.set_pos(starts[:, i].to(self.world.device), batch_index=env_index)
            robot.set_vel(torch.zeros(batch, 2, device=self.world.device), batch_index=env_index)
            goal.set_pos(goals[:, i].to(self.world.device), batch_index=env_index)

    def sample_starts_and_goals(self, batch: int, n: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Starts and goals (B, n, 2) of the ``batch`` environments being reset: starts uniform in the start box and apart,
        then :meth:`sample_goals` for them."""
        starts = sample_separated(batch, n, self.start_half_extent_m, self.start_separation_m)
        return starts, self.sample_goals(starts)

    def sample_goals(self, starts_m: torch.Tensor) -> torch.Tensor:
        """Goals (B, n, 2) for the starts (B, n, 2) of the environments being reset: uniform in the goal box, apart."""
        return sample_separated(starts_m.shape[0], starts_m.shape[1], self.goal_half_extent_m, self.goal_separation_m)

    def place(self, starts_m: torch.Tensor, goals_m: torch.Tensor) -> None:
        """Put every environment's robots at rest on ``starts_m`` (B, n, 2) with goals ``goals_m`` (B, n, 2)."""
        for i, (robot, goal) in enumerate(zip(self.world.agents, self.world.landmarks)):
            robot.set_pos(starts_m[:, i].to(self.world.device), batch_index=None)
            robot.set_vel(torch.zeros_like(starts_m[:, i]), batch_index=None)
            goal.set_pos(goals_m[:, i].to(self.world.device), batch_index=None)
        if self.drive is not None:
            self.drive.reset(self, None)
        self._team_state = None

    # ----- team quantities --------------------------------------------------------------------
    def goals(self) -> torch.Tensor:
        return torch.stack([g.state.pos for g in self.world.landmarks], dim=1)

    def team_state(self) -> torch.Tensor:
        """(B, n, 6): [q, p = m v, g] of every robot (no extra context)."""
        momenta = self.velocities() * self.robot_model.mass_kg
        return torch.cat([self.positions(), momenta, self.goals()], dim=-1)

    def goal_distances_m(self) -> torch.Tensor:
        """(B, n): ||q^i - g^i||."""
        return torch.linalg.vector_norm(self.positions() - self.goals(), dim=-1)


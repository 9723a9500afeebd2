"""The DARL1N scenarios as VMAS scenarios: food collection, grassland and adversarial share this base.

MPE-style physics as in DARL1N (REFERENCE.md section 3): dt 0.1 s, drag 0.25, contact forces off
(bodies pass through each other; overlaps are what rewards and catches count), positions clipped to
the arena [-w, w]^2, whose half-width w grows with the number of bodies. Food respawns uniformly when
eaten. Robots that are caught are deactivated: from then on they stand still, earn nothing and can
be neither caught nor targeted.

Adversaries are scripted (frozen) policies, VMAS scripted agents outside the learning team: each
pushes with its full force towards its target (``adversary_target``), a documented baseline in place
of DARL1N's MADDPG-trained adversaries.

Robot i's state: g^i is the nearest food; subclasses with adversaries add the context
c^i = [nearest active adversary - q^i, active^i] (n_extra = 3).
"""

from __future__ import annotations

import math

import torch
from vmas.simulator.core import Agent, Landmark, Sphere, World
from vmas.simulator.scenario import BaseScenario
from vmas.simulator.utils import Color

from world.scenarios.team_scenario import RobotModel, TeamScenario

FAR_M = 1e3
"""Stand-in distance to 'no such body' (an inactive target, an empty team)."""


def nearest(points: torch.Tensor, targets: torch.Tensor, valid: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """For (B, n, 2) points and (B, m, 2) targets: (distance (B, n), index (B, n)) of the nearest valid target."""
    distance = torch.cdist(points, targets, compute_mode="donot_use_mm_for_euclid_dist")
    if valid is not None:
        distance = torch.where(valid[:, None, :], distance, torch.full_like(distance, FAR_M))
    return distance.min(dim=-1)


def overlapping(a: torch.Tensor, b: torch.Tensor, reach_m: float) -> torch.Tensor:
    """(B, n, 2), (B, m, 2) -> (B, n, m) bool: centres closer than reach_m."""
    return torch.cdist(a, b, compute_mode="donot_use_mm_for_euclid_dist") < reach_m


class ForagingScenario(TeamScenario, BaseScenario):
    robot_model = RobotModel(dt_s=0.1, drag_per_step=0.25, mass_kg=1.0, max_speed_m_s=None, u_range_n=1.0)
    r_comm_m = 0.15
    episode_steps = 400
    robot_radius_m = 0.05
    adversary_radius_m = 0.05
    food_radius_m = 0.03
    adversary_max_speed_m_s: float | None = None
    adversary_u_range_n = 1.0

    # team sizes, overridden per scenario ---------------------------------------------------------
    def adversary_count(self, n_robots: int) -> int:
        return 0

    def food_count(self, n_robots: int) -> int:
        return n_robots

    def half_width_m(self, n_robots: int) -> float:
        raise NotImplementedError

    def adversary_target(self) -> torch.Tensor:
        """(B, m, 2) where each adversary heads."""
        raise NotImplementedError

    # world -----------------------------------------------------------------------------------------
    def make_world(self, batch_dim: int, device: torch.device, **kwargs) -> World:
        n = kwargs.pop("n_agents", 8)
        if kwargs:
            raise ValueError(f"{type(self).__name__}: unknown scenario options {sorted(kwargs)}")
        self.width_m = self.half_width_m(n)
        model = self.robot_model
        world = World(batch_dim=batch_dim, device=device, dt=model.dt_s, drag=model.drag_per_step,
                      x_semidim=self.width_m, y_semidim=self.width_m)
        for i in range(n):
            world.add_agent(Agent(name=f"robot_{i}", collide=False, shape=Sphere(self.robot_radius_m),
                                  max_speed=model.max_speed_m_s, u_range=model.u_range_n, color=Color.BLUE))
        for k in range(self.adversary_count(n)):
            world.add_agent(Agent(name=f"adversary_{k}", collide=False, shape=Sphere(self.adversary_radius_m),
                                  max_speed=self.adversary_max_speed_m_s, u_range=self.adversary_u_range_n,
                                  color=Color.RED, action_script=self._adversary_script))
        for f in range(self.food_count(n)):
            world.add_landmark(Landmark(name=f"food_{f}", collide=False, shape=Sphere(self.food_radius_m), color=Color.GREEN))
        self.active = torch.ones(batch_dim, n, dtype=torch.bool, device=device)
        self.adversary_active = torch.ones(batch_dim, self.adversary_count(n), dtype=torch.bool, device=device)
        self._adversary_push: torch.Tensor | None = None
        return world

    @property
    def adversaries(self) -> list[Agent]:
        return self.world.scripted_agents

    def adversary_positions(self) -> torch.Tensor:
        if not self.adversaries:
            return self.positions()[:, :0]
        return torch.stack([a.state.pos for a in self.adversaries], dim=1)

    def food_positions(self) -> torch.Tensor:
        return torch.stack([f.state.pos for f in self.world.landmarks], dim=1)

    def _uniform(self, batch: int) -> torch.Tensor:
        return (torch.rand(batch, 2, device=self.world.device) * 2 - 1) * self.width_m

    def reset_world_at(self, env_index: int | None = None) -> None:
        batch = self.world.batch_dim if env_index is None else 1
        for entity in (*self.world.agents, *self.world.landmarks):
            entity.set_pos(self._uniform(batch), batch_index=env_index)
            if isinstance(entity, Agent):
                entity.set_vel(torch.zeros(batch, 2, device=self.world.device), batch_index=env_index)
        rows = slice(None) if env_index is None else env_index
        self.active[rows] = True
        self.adversary_active[rows] = True

    # scripted adversaries and deactivation -----------------------------------------------------------
    def _adversary_script(self, agent: Agent, world: World) -> None:
        k = self.adversaries.index(agent)
        if k == 0:  # one batched decision for all adversaries per step
            heading = self.adversary_target() - self.adversary_positions()
            norm = torch.linalg.vector_norm(heading, dim=-1, keepdim=True).clamp_min(1e-9)
            push = heading / norm * self.adversary_u_range_n
            self._adversary_push = push * self.adversary_active[..., None]
        agent.action.u = self._adversary_push[:, k]

    def process_action(self, agent: Agent) -> None:
        if agent.action_script is None:
            agent.action.u = agent.action.u * self.active[:, self.robot_index(agent), None]

    def freeze_inactive(self) -> None:
        for i, robot in enumerate(self.team):
            robot.state.vel = robot.state.vel * self.active[:, i, None]
        for k, adversary in enumerate(self.adversaries):
            adversary.state.vel = adversary.state.vel * self.adversary_active[:, k, None]

    def eat_food(self) -> torch.Tensor:
        """(B, n) food items each active robot touches this step; eaten food respawns."""
        touching = overlapping(self.positions(), self.food_positions(), self.robot_radius_m + self.food_radius_m)
        touching = touching & self.active[..., None]
        eaten = touching.any(dim=1)  # (B, food)
        for f, food in enumerate(self.world.landmarks):
            if bool(eaten[:, f].any()):
                food.state.pos = torch.where(eaten[:, f, None], self._uniform(self.world.batch_dim), food.state.pos)
        return touching.sum(dim=-1).to(torch.float32)

    # policy state -------------------------------------------------------------------------------------
    def nearest_food(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(distance (B, n), position (B, n, 2)) of each robot's nearest food."""
        food = self.food_positions()
        distance, index = nearest(self.positions(), food)
        return distance, torch.gather(food, 1, index[..., None].expand(-1, -1, 2))

    def team_state(self) -> torch.Tensor:
        q = self.positions()
        state = [q, self.velocities() * self.robot_model.mass_kg, self.nearest_food()[1]]
        if self.n_extra:
            adversaries = self.adversary_positions()
            _, index = nearest(q, adversaries, self.adversary_active)
            closest = torch.gather(adversaries, 1, index[..., None].expand(-1, -1, 2))
            state += [closest - q, self.active[..., None].to(q.dtype)]
        return torch.cat(state, dim=-1)


def arena_half_width_m(bodies: int, table: dict[int, float]) -> float:
    """DARL1N's half-width for its team sizes; in between and beyond, the same density (w ~ sqrt(bodies))."""
    if bodies in table:
        return table[bodies]
    reference = max(k for k in table if k <= bodies) if bodies >= min(table) else min(table)
    return table[reference] * math.sqrt(bodies / reference)

"""Training robots that move as the deployed ones do: unicycles driven through the deployed mapping.

A scenario whose ``unicycle_time_scale`` is set (world/scenarios/team_scenario.py) is stepped by VMAS as a damped
double integrator, and then, every step, this drive moves its robots as a deployed robot of a policy with that
time scale moves (controllers/robot_runtime.drive_step, the composition every deployed robot calls):

1. the policy's force u^i integrates its planar velocity v^i with the trained model (VMAS's own update, so v^i is
   the velocity VMAS integrated, before any contact force);
2. v^i / time_scale is mapped to the unicycle command (v, w) of the point 0.05 m ahead of the robot
   (controllers/unicycle_mapping.py: the turn cap and the wheel limit included);
3. the pose follows that command, held, for the ``policy_period_ticks`` world ticks of 0.033 s a deployed step
   spans (world/kinematic.unicycle_arc, the kinematic world's exact arc): time_scale x dt of the world's time;
   and a wall stopping the centre at the world's bounds, tick by tick, as in the kinematic world;
4. VMAS's contact push of the step (where it moved the centre beyond q + dt v^i) is added, within the bounds.

The robot's velocity in VMAS is then set to v^i, so that the state the policy observes is the deployed one,
x^i = [q^i (the centre), m v^i (the velocity it integrates itself), g^i]; the heading is hidden from it, as it is
deployed. Headings start uniform on (-pi, pi], as world/contract.initial_layout draws them. The arc runs in the
world's time and the velocity in the policy's, so the centre covers the same path as deployed in the same number
of steps.
"""

from __future__ import annotations

import numpy as np
import torch

from controllers.robot_runtime import CONTROL_PERIOD_S, PlanarModel, drive_step, policy_period_ticks
from world.kinematic import unicycle_arc
from world.scenarios import SCENARIOS
from world.scenarios.team_scenario import TeamScenario


class UnicycleDrive:
    """Moves a scenario's robots as unicycles after every VMAS step; see the module docstring."""

    def __init__(self, scenario: TeamScenario, control_period_s: float = CONTROL_PERIOD_S, seed: int = 0):
        """For a scenario whose ``unicycle_time_scale`` is set (the deployment's time scale the robots move with)."""
        if scenario.unicycle_time_scale is None:
            raise ValueError(f"{type(scenario).__name__} has no unicycle_time_scale: its robots are double integrators")
        model = scenario.robot_model
        self.model = PlanarModel(model.mass_kg, model.drag_per_step, model.dt_s, model.max_speed_m_s)
        self.time_scale, self.control_period_s = float(scenario.unicycle_time_scale), float(control_period_s)
        self.ticks = policy_period_ticks(model.dt_s * self.time_scale, control_period_s)
        self.rng = np.random.default_rng(seed)
        self.poses: np.ndarray | None = None
        """(B, n, 3) every robot's centre and heading after the last step."""
        self.velocities_m_s: np.ndarray | None = None
        """(B, n, 2) the planar velocity every robot integrates (the policy's time)."""

    def reset(self, scenario: TeamScenario, env_index: int | None) -> None:
        """Headings drawn anew, velocities zero, for every environment or one, where the scenario placed the robots."""
        positions = scenario.positions().detach().cpu().numpy().astype(float)
        batch, n = positions.shape[:2]
        if self.poses is None or env_index is None:
            self.poses = np.zeros((batch, n, 3))
            self.velocities_m_s = np.zeros((batch, n, 2))
        rows = slice(None) if env_index is None else slice(env_index, env_index + 1)
        count = batch if env_index is None else 1
        self.poses[rows, :, :2] = positions[rows]
        self.poses[rows, :, 2] = self.rng.uniform(-np.pi, np.pi, (count, n))
        self.velocities_m_s[rows] = 0.0
        self._write(scenario)

    def after_step(self, scenario: TeamScenario) -> None:
        """Replace VMAS's holonomic move of the step just taken by the deployed unicycle's."""
        batch, n = self.poses.shape[:2]
        forces = torch.stack([agent.action.u for agent in scenario.team], dim=1).detach().cpu().numpy().astype(float)
        stepped = scenario.positions().detach().cpu().numpy().astype(float)
        flat_poses = self.poses.reshape(-1, 3)
        velocity, command = drive_step(self.model, self.velocities_m_s.reshape(-1, 2), forces.reshape(-1, 2), flat_poses,
                                       self.time_scale)
        pushed = stepped.reshape(-1, 2) - (flat_poses[:, :2] + self.model.dt_s * velocity)
        bounds = np.array([np.inf if b is None else b for b in (scenario.world.x_semidim, scenario.world.y_semidim)])
        poses = flat_poses
        for _ in range(self.ticks):  # the kinematic world's ticks (world/kinematic.py), a wall stopping the centre
            poses = unicycle_arc(poses, command, self.control_period_s)
            poses[:, :2] = np.clip(poses[:, :2], -bounds, bounds)
        poses[:, :2] = np.clip(poses[:, :2] + pushed, -bounds, bounds)
        self.poses = poses.reshape(batch, n, 3)
        self.velocities_m_s = velocity.reshape(batch, n, 2)
        self._write(scenario)

    def _write(self, scenario: TeamScenario) -> None:
        device = scenario.world.device
        for i, agent in enumerate(scenario.team):
            agent.set_pos(torch.as_tensor(self.poses[:, i, :2], dtype=torch.float32, device=device), batch_index=None)
            agent.set_vel(torch.as_tensor(self.velocities_m_s[:, i], dtype=torch.float32, device=device), batch_index=None)


def open_scenario(name: str, seed: int = 0) -> TeamScenario:
    """The registered scenario ``name`` as VMAS takes it (``vmas.make_env(scenario=...)``), with its drive attached
    where its robots are unicycles (``seed``: their headings)."""
    scenario = SCENARIOS[name]()
    if scenario.unicycle_time_scale is not None:
        scenario.drive = UnicycleDrive(scenario, seed=seed)
    return scenario

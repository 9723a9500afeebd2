"""Sampling (paper Sec. VI-A): robots gather the values of an unknown field over a grid, each cell once.

VMAS's ``sampling`` scenario: a 40 x 40 grid of 0.05 m cells on [-1, 1]^2 holds the sum of 3
Gaussians (covariance 0.05 I, random centres), normalised to a maximum of 1; robots of radius
0.025 m in a bounded world (0.975 m) carry a 12-ray LiDAR (range 0.2 m) that sees other robots.
r_comm = 0.75 m, 1000 steps per episode (Appendix B).

Robot i's state: there is no goal, so g^i is the arena centre (0, 0); the context c^i is the LiDAR's
12 ranges, the field's value in the 8 cells around the robot and in its own cell (0 once sampled):
n_extra = 21.

Reward of every robot per step (shared): the sum of the values of the cells the robots sampled for
the first time at this step (VMAS's shared reward). A full reset computes the normalisation over
the grid in one batched evaluation (VMAS loops over the 1600 cells in Python).
"""

from __future__ import annotations

import torch
from vmas.scenarios.sampling import Scenario as VmasSampling

from world.scenarios.team_scenario import RobotModel, TeamScenario

NEIGHBOUR_CELLS = ((1, 0), (-1, 0), (0, 1), (0, -1), (-1, -1), (1, -1), (-1, 1), (1, 1))


class Sampling(TeamScenario, VmasSampling):
    robot_model = RobotModel(dt_s=0.1, drag_per_step=0.25, mass_kg=1.0, max_speed_m_s=None, u_range_n=1.0)
    r_comm_m = 0.75
    n_extra = 21
    episode_steps = 1000

    def nomrlize_pdf(self, env_index: int | None = None) -> None:  # VMAS's name; batched over the grid
        if env_index is not None:
            return super().nomrlize_pdf(env_index)
        xs = torch.arange(-self.xdim, self.xdim, self.grid_spacing, device=self.world.device)
        ys = torch.arange(-self.ydim, self.ydim, self.grid_spacing, device=self.world.device)
        grid = torch.stack(torch.meshgrid(xs, ys, indexing="ij"), dim=-1).reshape(-1, 1, 2)  # (cells, 1, 2)
        density = sum(g.log_prob(grid.expand(-1, self.world.batch_dim, -1)).exp() for g in self.gaussians)
        self.max_pdf = density.max(dim=0).values

    def field_values(self, points: torch.Tensor) -> torch.Tensor:
        """(B, m, 2) points -> (B, m): VMAS's ``sample`` for many points at once (normalised field value,
        0 outside the grid or in a cell already sampled), without marking cells."""
        outside = (points[..., 0].abs() > self.xdim) | (points[..., 1].abs() > self.ydim)
        clamped = torch.stack([points[..., 0].clamp(-self.world.x_semidim, self.world.x_semidim),
                               points[..., 1].clamp(-self.world.y_semidim, self.world.y_semidim)], dim=-1)
        index = clamped / self.grid_spacing
        index = torch.stack([index[..., 0] + self.n_x_cells / 2, index[..., 1] + self.n_y_cells / 2], dim=-1).long()
        flat = clamped.transpose(0, 1)  # (m, B, 2): the Gaussians are batched over environments
        density = sum(g.log_prob(flat).exp() for g in self.gaussians).transpose(0, 1)
        if self.norm:
            density = density / self.max_pdf[:, None]
        rows = torch.arange(points.shape[0], device=points.device)[:, None]
        sampled = self.sampled[rows, index[..., 0], index[..., 1]]
        return torch.where(sampled | outside, torch.zeros_like(density), density)

    def cell_values(self) -> torch.Tensor:
        """(B, n, 9): unsampled field values in the 8 cells around each robot and in its own cell."""
        offsets = torch.tensor((*NEIGHBOUR_CELLS, (0, 0)), dtype=torch.float32, device=self.world.device) * self.grid_spacing
        points = (self.positions()[:, :, None, :] + offsets).reshape(self.world.batch_dim, -1, 2)
        return self.field_values(points).reshape(self.world.batch_dim, len(self.team), len(offsets))

    def team_state(self) -> torch.Tensor:
        q = self.positions()
        lidar = torch.stack([a.sensors[0].measure() for a in self.world.agents], dim=1)
        centre = torch.zeros_like(q)
        return torch.cat([q, self.velocities() * self.robot_model.mass_kg, centre, lidar, self.cell_values()], dim=-1)

    def team_reward(self) -> torch.Tensor:
        newly_sampled = torch.stack([self.sample(a.state.pos, update_sampled_flag=True, norm=self.norm)
                                     for a in self.world.agents], dim=-1)
        return newly_sampled.sum(dim=-1, keepdim=True).expand(-1, len(self.world.agents)).clone()

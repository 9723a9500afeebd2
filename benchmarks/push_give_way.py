"""How far a robot resting on its goal gives way when a neighbour pushes into it: VMAS's contacts against PyBullet's.

    .venv/bin/python benchmarks/push_give_way.py [--out RUN_DIR]

Robot B starts 0.3 m behind robot A and drives straight at it, A's centre offset sideways by 0 (head-on) or
0.03 m (glancing), for 10.6 deployed seconds:
- VMAS: robotarium_navigation_team_crossing_crowded_bodies (contacts on the GTernal's body), native time (40 steps of
  0.1 s, 10.6 s deployed at the time scale 2.64). B applies its full 1 N; A applies nothing, or holds its goal with a
  PD force (4 N/m, 2 N s/m, clipped to 1 N); and the same in robotarium_navigation_team_crossing_unicycle, whose
  robots move as the deployed unicycles (headings drawn at random), with VMAS's contacts on the 0.22 m disc, and in
  robotarium_navigation_team_crossing_crowded_gripping, whose touching bodies cannot slide along each other;
- PyBullet: the deployed world, 320 ticks of 0.033 s; B drives at 0.15 m/s (the trained top speed deployed), straight
  ahead or steering the point 0.05 m ahead of it to a goal beyond A (the deployed mapping); A's wheels are held at
  zero, A facing B (pushed along its wheels' rolling) or turned a quarter (pushed across them); the chassis' friction
  as deployed (PyBullet's default) or none.
Printed: how far A was moved, and whether B got past A (B's centre beyond A's along the push).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from configuration.benchmark_record import BenchmarkRecord, add_out_argument  # noqa: E402
from controllers.unicycle_mapping import planar_to_unicycle, projected_points  # noqa: E402
from training.team_env import TeamEnv  # noqa: E402
from world.pybullet_world import PyBulletWorld  # noqa: E402

SCENARIO = "robotarium_navigation_team_crossing_crowded_bodies"
UNICYCLE_SCENARIO = "robotarium_navigation_team_crossing_unicycle"
GRIPPING_SCENARIO = "robotarium_navigation_team_crossing_crowded_gripping"
GAP_M = 0.3
OFFSETS_M = (0.0, 0.03)
VMAS_STEPS = 40
PYBULLET_TICKS = 320
PUSH_SPEED_M_S = 0.15
HOLD_STIFFNESS_N_PER_M = 4.0
HOLD_DAMPING_N_S_PER_M = 2.0


def vmas_push(scenario: str, offset_m: float, a_holds_its_goal: bool) -> tuple[float, bool]:
    """A's displacement (m) after B pushed for VMAS_STEPS, and whether B got past A."""
    env = TeamEnv(scenario, n_robots=2, num_envs=1, seed=0)
    a_goal = torch.tensor([0.0, offset_m])
    starts = torch.stack([a_goal, torch.tensor([-GAP_M, 0.0])])[None]
    goals = torch.stack([a_goal, torch.tensor([1.0, 0.0])])[None]
    batch = env.place(starts, goals)
    for _ in range(VMAS_STEPS):
        state = batch.states[0]
        action = torch.zeros(1, 2, 2)
        action[0, 1] = torch.tensor([1.0, 0.0])
        if a_holds_its_goal:
            velocity = state[0, 2:4] / env.scenario.robot_model.mass_kg
            hold = -HOLD_STIFFNESS_N_PER_M * (state[0, 0:2] - a_goal) - HOLD_DAMPING_N_S_PER_M * velocity
            action[0, 0] = hold.clamp(-1.0, 1.0)
        batch = env.step(action).next_start
    positions = batch.states[0, :, 0:2]
    return float(torch.linalg.vector_norm(positions[0] - a_goal)), bool(positions[1, 0] > positions[0, 0])


def pybullet_push(offset_m: float, a_heading_rad: float, b_steers: bool,
                  chassis_friction: float | None) -> tuple[float, bool]:
    """A's displacement (m) after B drove into it for PYBULLET_TICKS, and whether B got past A.

    ``b_steers``: B drives the point 0.05 m ahead of it toward a goal 1.3 m beyond its start, through A, at
    PUSH_SPEED_M_S (the deployed unicycle mapping); else B drives straight ahead. ``chassis_friction``: the robots'
    chassis' lateral friction (None: the world's, PyBullet's default)."""
    world = PyBulletWorld(2)
    if chassis_friction is not None:
        for robot in world.robots:
            world.client.changeDynamics(robot, -1, lateralFriction=chassis_friction)
    poses = start = world.reset(np.array([[0.0, offset_m, a_heading_rad], [-GAP_M, 0.0, 0.0]])).poses
    b_goal = np.array([1.0, 0.0])
    for _ in range(PYBULLET_TICKS):
        command_b = np.array([PUSH_SPEED_M_S, 0.0])
        if b_steers:
            heading = b_goal - projected_points(poses[1:2])[0]
            command_b = planar_to_unicycle((PUSH_SPEED_M_S * heading / np.linalg.norm(heading))[None], poses[1:2])[0]
        poses = world.step(np.array([[0.0, 0.0], command_b])).poses
    world.close()
    return float(np.linalg.norm(poses[0, :2] - start[0, :2])), bool(poses[1, 0] > poses[0, 0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_out_argument(parser)
    args = parser.parse_args()
    record = BenchmarkRecord.from_arguments(__file__, __doc__, args.out)
    table = record.table("A robot on its goal, pushed by a neighbour for 10.6 deployed seconds",
                         ["world", "A", "offset (m)", "A moved (m)", "B got past"])
    for scenario, world in ((SCENARIO, "VMAS, GTernal bodies"), (UNICYCLE_SCENARIO, "VMAS, unicycle drive"),
                            (GRIPPING_SCENARIO, "VMAS, gripping contacts")):
        for offset in OFFSETS_M:
            for holds in (False, True):
                moved, past = vmas_push(scenario, offset, holds)
                table.row(world, "holds its goal (PD)" if holds else "applies nothing", f"{offset:.2f}", f"{moved:.3f}",
                          "yes" if past else "no")
    for offset in OFFSETS_M:
        for heading, facing in ((np.pi, "faces B"), (np.pi / 2, "sideways")):
            for steers in (False, True):
                for friction in (None, 0.0):
                    moved, past = pybullet_push(offset, heading, steers, friction)
                    pusher = "B steers its point to a goal past A" if steers else "B drives straight"
                    chassis = "frictionless chassis" if friction == 0.0 else "chassis friction as deployed"
                    table.row("PyBullet", f"{facing}, wheels held; {pusher}; {chassis}", f"{offset:.2f}",
                              f"{moved:.3f}", "yes" if past else "no")
    record.finish()


if __name__ == "__main__":
    main()

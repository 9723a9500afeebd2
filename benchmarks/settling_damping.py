"""Whether a deployed team's robots can come to rest: the step map of each robot's own velocity where the team stopped.

For each checkpoint and seed, the deployed team of fast mode runs in the kinematic world (certificate off, perfect
messages; benchmarks/unicycle_settling.py's runs). At the team's final positions, every robot at rest, the policy step
maps robot i's velocity v^i to (1 - drag) v^i + dt a^i(p^i = m v^i) / m (controllers/unicycle_mapping.PlanarModel),
the others held. Its Jacobian there, (1 - drag) I + dt da^i/dp^i, is found by central differences through the three
rounds (controllers/three_rounds.py, the numpy runtime a robot runs). Its spectral radius rho is below 1 where rest is
a stable state of that step, and above 1 where a velocity that starts small grows and flips sign every step until the
tanh of the action bounds it: the robot chatters in place instead of settling. Printed per checkpoint: success,
the robots per run that chatter over the run's last 30 policy steps (speed above 5 mm/s and a velocity that reverses
on most steps), and the median rho of the robots by how many neighbours they hear at the end.

Usage: python benchmarks/settling_damping.py CHECKPOINT [CHECKPOINT ...] [--robots 8] [--seeds 3] [--first-seed 0]
       [--ticks 1800] [--out RUN_DIR]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.unicycle_settling import deployed_paths, settling  # noqa: E402
from configuration.benchmark_record import BenchmarkRecord, add_out_argument  # noqa: E402
from controllers.robot_runtime import deployment_r_comm_m, load_checkpoint_policy  # noqa: E402
from controllers.rollout import adjacency_within  # noqa: E402
from controllers.three_rounds import team_rounds  # noqa: E402
from controllers.unicycle_mapping import projected_points  # noqa: E402

WINDOW_STEPS = 30
"""Policy steps at the end of a run over which chatter is judged."""
CHATTER_SPEED_M_S = 0.005
NEIGHBOUR_BINS = ("0", "1", "2", "3", "4+")
FINITE_DIFFERENCE_M_S = 1e-4


def rest_step_radius(policy, positions: np.ndarray, goals: np.ndarray, adjacency: np.ndarray, r_comm_m: float) -> np.ndarray:
    """rho of each robot's own velocity step map at ``positions`` (n, 2) with every robot at rest, on the disk graph
    ``adjacency`` of radius ``r_comm_m``, (n,)."""
    n = len(positions)
    states = np.concatenate([positions, np.zeros((n, 2)), goals, np.zeros((n, policy.n_extra))], axis=1)
    radii = np.empty(n)
    for i in range(n):
        columns = []
        for axis in range(2):
            actions = []
            for sign in (1.0, -1.0):
                moved = states.copy()
                moved[i, 2 + axis] = sign * FINITE_DIFFERENCE_M_S * policy.mass_kg
                mean = team_rounds(policy, moved, adjacency, r_comm_m=r_comm_m).mean[i]
                actions.append(policy.squash(mean))
            columns.append((actions[0] - actions[1]) / (2 * FINITE_DIFFERENCE_M_S))  # d a^i / d v^i
        step_map = (1.0 - policy.drag_per_step) * np.eye(2) + policy.dt_s * np.array(columns).T / policy.mass_kg
        radii[i] = np.abs(np.linalg.eigvals(step_map)).max()
    return radii


def chattering(velocities: np.ndarray) -> np.ndarray:
    """(steps, n, 2) internal velocities of the last policy steps -> which robots chatter, (n,) bool."""
    speeds = np.linalg.norm(velocities, axis=-1)
    reversals = (velocities[1:] * velocities[:-1]).sum(axis=-1) < 0.0
    return (speeds.mean(axis=0) > CHATTER_SPEED_M_S) & (reversals.mean(axis=0) > 0.5)


def neighbour_bin(count: int) -> str:
    return NEIGHBOUR_BINS[min(count, len(NEIGHBOUR_BINS) - 1)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", type=Path, nargs="+")
    parser.add_argument("--robots", type=int, default=8)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--ticks", type=int, default=1800)
    add_out_argument(parser)
    args = parser.parse_args()
    record = BenchmarkRecord.from_arguments(__file__, __doc__, args.out)
    table = record.table(f"{args.robots} robots, {args.ticks} ticks, certificate off, perfect messages, kinematic world, "
                         f"seeds {args.first_seed}-{args.first_seed + args.seeds - 1}",
                         ["checkpoint", "success", "chattering robots per run",
                          *(f"median rho, {b} neighbours" for b in NEIGHBOUR_BINS)])
    for checkpoint in args.checkpoints:
        policy, r_comm_m = load_checkpoint_policy(checkpoint), deployment_r_comm_m(checkpoint)
        paths, chatter, radii = [], [], {b: [] for b in NEIGHBOUR_BINS}
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            velocities = []

            def observe(tick: int, team) -> None:
                if team.robots[0].due(tick):
                    velocities.append([robot.velocity_m_s.copy() for robot in team.robots])

            poses, goals = deployed_paths(checkpoint, args.robots, "perfect", seed, args.ticks, False, observe)
            paths.append((poses, goals))
            chatter.append(chattering(np.array(velocities[-WINDOW_STEPS:])).sum())
            points = projected_points(poses[-1], policy.observed_point_m)
            adjacency = adjacency_within(points, r_comm_m)
            heard = adjacency.sum(axis=1) - 1
            for count, rho in zip(heard, rest_step_radius(policy, points, goals, adjacency, r_comm_m)):
                radii[neighbour_bin(int(count))].append(rho)
        table.row(checkpoint.name, f"{settling(paths)[0]:.2f}", f"{np.mean(chatter):.1f}",
                  *(f"{np.median(radii[b]):.2f} ({len(radii[b])})" if radii[b] else "-" for b in NEIGHBOUR_BINS))
    table.notes.append("rho < 1: rest is stable under the policy step; rho > 1: the velocity grows and flips sign each "
                       "step. In brackets: how many robots.")
    record.finish()


if __name__ == "__main__":
    main()

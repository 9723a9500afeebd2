"""What the unicycle mapping does to a deployed team: the same runs with robots that move exactly as their model says.

For each checkpoint, profile and seed, the deployed team of fast mode (agents/fast_run.py: every robot's three rounds
through its own receiving end, its trained model integrating the planar velocity) is run twice in the kinematic world:
- ``unicycle``: as deployed, each robot's planar velocity mapped to a unicycle command for the point
  ``DEFAULT_PROJECTION_M`` ahead of it (controllers/unicycle_mapping.py);
- ``holonomic``: every robot's centre moved by exactly that planar velocity (in the world's time) each tick, the
  double integrator the policy was trained on, with no heading to turn.
Prints, per pair: the success rate (centre within 0.075 m of the goal at the end), the mean final distance, the
robots that end near their goal without settling (0.075-0.2 m), and the travel per robot. A policy whose successes
differ between the two loses them to the mapping, not to its neighbours or its messages.

Usage: python benchmarks/unicycle_settling.py CHECKPOINT [CHECKPOINT ...] [--robots 8] [--seeds 3] [--first-seed 1000]
       [--profiles perfect silent] [--ticks 1800] [--out RUN_DIR]
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents.fast_run import team_links  # noqa: E402
from agents.launcher import load_experiment  # noqa: E402
from configuration.benchmark_record import BenchmarkRecord, add_out_argument  # noqa: E402
from controllers.robot_runtime import GOAL_REACHED_M, TeamRuntime, load_checkpoint_policy  # noqa: E402
from world.accounting import Accounting  # noqa: E402
from world.contract import initial_layout  # noqa: E402
from world.server import advance_world, make_backend  # noqa: E402

NEAR_M = 0.2
"""A robot that ends within this of its goal but not on it has come and not settled."""


def deployed_paths(checkpoint: Path, robots: int, profile: str, seed: int, ticks: int, holonomic: bool,
                   observe: Callable[[int, TeamRuntime], None] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(poses (ticks + 1, n, 3), goals (n, 2)) of one run, certificate off, kinematic world or ``holonomic`` robots.
    ``observe(tick, team)``: called after each tick's policy rounds (the team's robots hold their state then)."""
    config, _ = load_experiment(None, {"checkpoint": str(checkpoint), "robots": robots, "profile": profile, "seed": seed,
                                       "backend": "kinematic", "ticks": ticks, "barrier_certificate": False})
    world_config = config.world_config()
    starts, goals = initial_layout(world_config)
    policy = load_checkpoint_policy(config.checkpoint)
    team = TeamRuntime(policy, team_links(config.profile, config.seed, config.r_comm_m, robots,
                                          1000 * config.round_deadline_s),
                       control_period_s=world_config.control_period_s, r_comm_m=config.r_comm_m)
    poses = np.array(starts, dtype=float)
    trace = [poses.copy()]
    if holonomic:
        for tick in range(ticks):
            team.tick(tick, poses, goals)
            if observe is not None:
                observe(tick, team)
            velocities = np.array([robot.velocity_m_s for robot in team.robots]) / policy.time_scale
            poses[:, :2] += velocities * world_config.control_period_s
            trace.append(poses.copy())
        return np.array(trace), np.asarray(goals)[:, :2]
    backend, accounting, alive = make_backend(world_config), Accounting(robots), np.ones(robots, dtype=bool)
    try:
        step = backend.reset(starts)
        trace = [step.poses]
        for tick in range(ticks):
            step, _, _ = advance_world(backend, accounting, team.tick(tick, step.poses, goals), alive)
            if observe is not None:
                observe(tick, team)
            trace.append(step.poses)
    finally:
        backend.close()
    return np.array(trace), np.asarray(goals)[:, :2]


def settling(paths: list[tuple[np.ndarray, np.ndarray]]) -> tuple[float, float, float, float]:
    """(success rate, mean final distance (m), robots near but not on their goal per run, travel per robot (m))."""
    final = np.concatenate([np.linalg.norm(poses[-1, :, :2] - goals, axis=-1) for poses, goals in paths])
    travel = np.concatenate([np.linalg.norm(np.diff(poses[:, :, :2], axis=0), axis=-1).sum(axis=0) for poses, _ in paths])
    near = ((final >= GOAL_REACHED_M) & (final < NEAR_M)).sum() / len(paths)
    return float((final < GOAL_REACHED_M).mean()), float(final.mean()), float(near), float(travel.mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", type=Path, nargs="+")
    parser.add_argument("--robots", type=int, default=8)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--first-seed", type=int, default=1000, help="1000: the learned-avoidance screen's seeds")
    parser.add_argument("--profiles", nargs="+", default=["perfect", "silent"])
    parser.add_argument("--ticks", type=int, default=1800)
    add_out_argument(parser)
    args = parser.parse_args()
    record = BenchmarkRecord.from_arguments(__file__, __doc__, args.out)
    table = record.table(f"{args.robots} robots, {args.ticks} ticks, certificate off, kinematic world, seeds "
                         f"{args.first_seed}-{args.first_seed + args.seeds - 1}",
                         ["checkpoint", "profile", "robots move", "success", "final distance (m)",
                          f"near, not settled (< {NEAR_M:g} m) per run", "travel (m)"])
    for checkpoint in args.checkpoints:
        for profile in args.profiles:
            for holonomic in (False, True):
                paths = [deployed_paths(checkpoint, args.robots, profile, seed, args.ticks, holonomic)
                         for seed in range(args.first_seed, args.first_seed + args.seeds)]
                success, final_m, near, travel_m = settling(paths)
                table.row(checkpoint.name, profile, "holonomic" if holonomic else "unicycle", f"{success:.2f}",
                          f"{final_m:.3f}", f"{near:.1f}", f"{travel_m:.2f}")
    record.finish()


if __name__ == "__main__":
    main()

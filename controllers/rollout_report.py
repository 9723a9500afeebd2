"""``phmarl rollout``: roll a team out in-process with the three-round numpy runtime and report.

The report shows the team's progress every few steps, then checks, on every visited state, that the
batched torch policy gives the same actions and dH/dx as the robots' own three-round computation,
and times the per-robot computation. Without a checkpoint it builds a policy with random weights
(seeded) and says so: an untrained policy shows the machinery, not task performance.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import torch

from controllers.actor import SquashedGaussianActor
from controllers.architecture import PolicyArchitecture
from controllers.checkpoint import load_checkpoint, save_checkpoint
from controllers.neighbourhood import adjacency_from_positions
from controllers.numpy_runtime import PolicyRuntime
from controllers.robot_runtime import GOAL_REACHED_M
from controllers.rollout import adjacency_within, random_team, rollout


def _policy(checkpoint: Path | None, seed: int, workdir: Path) -> tuple[SquashedGaussianActor, PolicyRuntime, str]:
    if checkpoint is None:
        torch.manual_seed(seed)
        actor = SquashedGaussianActor(PolicyArchitecture()).to(torch.float64)
        checkpoint = save_checkpoint(workdir / "untrained", actor, config={"note": "random weights", "seed": seed})
        label = f"untrained pH-MARL policy (random weights, seed {seed})"
    else:
        label = f"checkpoint {checkpoint}"
    loaded = load_checkpoint(checkpoint, dtype=torch.float64)
    return loaded.actor, PolicyRuntime.load(loaded.weights_path), label


def report_rollout(checkpoint: Path | None, robots: int, steps: int, seed: int, r_comm_m: float,
                   out: TextIO, every: int = 20) -> dict[str, Any]:
    """Run the rollout, print progress and the checks to ``out``, and return the summary."""
    with tempfile.TemporaryDirectory() as workdir:
        actor, runtime, label = _policy(checkpoint, seed, Path(workdir))
    initial = random_team(robots, seed)
    print(f"rollout: {label}; {robots} robots, {steps} steps of {runtime.dt_s} s, r_comm {r_comm_m} m", file=out)
    print(f"{'step':>6} {'mean goal dist (m)':>19} {'mean speed (m/s)':>17} {'mean neighbours':>16}", file=out)

    def progress(step: int, states: np.ndarray) -> None:
        if (step + 1) % every == 0 or step + 1 == steps:
            distance = np.linalg.norm(states[:, 0:2] - states[:, 4:6], axis=1).mean()
            speed = np.linalg.norm(states[:, 2:4], axis=1).mean() / runtime.mass_kg
            neighbours = (adjacency_within(states[:, 0:2], r_comm_m).sum(axis=1) - 1).mean()
            print(f"{step + 1:>6} {distance:>19.3f} {speed:>17.3f} {neighbours:>16.2f}", file=out)

    started = time.perf_counter()
    result = rollout(runtime, initial, steps, r_comm_m, on_step=progress)
    per_robot_tick_ms = 1e3 * (time.perf_counter() - started) / (steps * robots)

    visited = torch.from_numpy(result.states[:-1])
    adjacency = adjacency_from_positions(visited[..., 0:2], r_comm_m)
    batched = actor(visited, adjacency, deterministic=True)
    action_gap = float(np.abs(batched.mean_action.detach().numpy() - result.actions).max())
    gradient_gap = float(np.abs(batched.policy.dH_dx.detach().numpy() - result.hamiltonian_gradients).max())
    final = result.goal_distances_m()[-1]
    summary = {
        "policy": label,
        "robots": robots,
        "steps": steps,
        "dt_s": runtime.dt_s,
        "r_comm_m": r_comm_m,
        "initial_goal_distance_mean_m": float(result.goal_distances_m()[0].mean()),
        "final_goal_distance_mean_m": float(final.mean()),
        "success_rate": float((final < GOAL_REACHED_M).mean()),
        "max_action_gap_torch_vs_three_rounds": action_gap,
        "max_dH_dx_gap_torch_vs_three_rounds": gradient_gap,
        "three_rounds_ms_per_robot_tick": per_robot_tick_ms,
    }
    print(f"final mean goal distance {summary['final_goal_distance_mean_m']:.3f} m "
          f"(from {summary['initial_goal_distance_mean_m']:.3f} m); success rate {summary['success_rate']:.2f} "
          f"(within {GOAL_REACHED_M} m)", file=out)
    print(f"batched torch vs three rounds on all {steps * robots} robot-steps: max |action gap| {action_gap:.1e}, "
          f"max |dH/dx gap| {gradient_gap:.1e}", file=out)
    print(f"three rounds, numpy: {per_robot_tick_ms:.3f} ms per robot per tick (in-process, all rounds)", file=out)
    return summary

"""Whether SAC's actor loss pushes a learned pair energy one way (issue: a pH-MARL policy that learns to keep apart).

For each training run folder given (``phmarl train --run-dir``; the policy needs ``architecture.pair_energy``), from
its ``training_state.pt`` (actor, critics, temperature and replay buffer as the run left them):
- phi_theta(d) and its slope d phi / d d at d = 0.15 ... 0.75 m (negative: a repulsion);
- the gradient of the actor's loss, alpha log pi(a~ | s) - min_k Q_k(s, a~), on ``--batches`` replay batches of 256, per
  parameter group (pair energy, H, J and R trunks): its mean norm per batch, the norm of its mean over the batches,
  and per weight the t-statistic |mean| / (std / sqrt(batches)). A group whose weights mostly have t > 3 is pushed
  one way; a median t near 0.7 (what noise alone gives) means its updates are a random walk;
- how saturated the squashed mean action is where robots meet: tanh'(mu) = 1 - tanh(mu)^2 per axis, averaged over the
  robot-steps with another robot within 0.4 m and over all, with the share of axes under 0.1 (the run's
  ``checkpoints/latest`` on its training scenario, 32 environments, 200 steps, mean actions).
Prints the machine first.

Usage: python benchmarks/pair_energy_signal.py RUN_DIR [RUN_DIR ...] [--batches 40] [--seed 0] [--out RUN_DIR]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from configuration.benchmark_record import BenchmarkRecord, add_out_argument  # noqa: E402
from configuration import from_mapping  # noqa: E402
from controllers.actor import SquashedGaussianActor  # noqa: E402
from training.loop import TRAINING_STATE_FILE, policy_architecture  # noqa: E402
from training.replay_buffer import ReplayBuffer  # noqa: E402
from training.sac import SoftActorCritic  # noqa: E402
from training.team_env import TeamEnv  # noqa: E402
from controllers.checkpoint import load_checkpoint  # noqa: E402
from training.training_config import TrainConfig  # noqa: E402

DISTANCES_M = (0.15, 0.22, 0.3, 0.4, 0.5, 0.75)
BATCH_SIZE = 256


def run_config(run_dir: Path) -> TrainConfig:
    return from_mapping(TrainConfig, json.loads((run_dir / "config.json").read_text()))


def restored_learner(run_dir: Path, config: TrainConfig) -> tuple[SoftActorCritic, ReplayBuffer]:
    architecture = policy_architecture(config)
    if not architecture.pair_energy:
        raise SystemExit(f"{run_dir}: its policy has no pair energy (architecture.pair_energy)")
    sac = SoftActorCritic(SquashedGaussianActor(architecture), config.scenario.n_robots, config.sac)
    state = torch.load(run_dir / TRAINING_STATE_FILE, weights_only=False)
    sac.load_state_dict(state["sac"])
    buffer = ReplayBuffer(config.sac.replay_size, config.scenario.n_robots, architecture.token_dim)
    buffer.load_state_dict(state["buffer"])
    return sac, buffer


def pair_energy_profile(sac: SoftActorCritic) -> tuple[list[float], list[float]]:
    distances = torch.tensor(DISTANCES_M)
    with torch.no_grad():
        phi, gradient = sac.actor.mean.pair_energy(torch.stack([distances, torch.zeros_like(distances)], dim=-1))
    return phi.tolist(), gradient[:, 0].tolist()  # along +x: d phi / d d


def gradient_statistics(sac: SoftActorCritic, buffer: ReplayBuffer, batches: int) -> dict[str, dict[str, float]]:
    mean_policy = sac.actor.mean
    groups = {"pair energy": list(mean_policy.pair_energy.parameters()), "H trunk": list(mean_policy.trunk_H.parameters()),
              "J trunk": list(mean_policy.trunk_J.parameters()), "R trunk": list(mean_policy.trunk_R.parameters())}
    samples: dict[str, list[torch.Tensor]] = {name: [] for name in groups}
    for _ in range(batches):
        batch = buffer.sample(BATCH_SIZE)
        sampled = sac.sample(batch.states, batch.adjacency, create_graph=True)
        q = sac.critic(batch.states, sampled.action).min(dim=0).values
        loss = (sac.alpha * sampled.log_prob - q).mean()
        for name, parameters in groups.items():
            gradients = torch.autograd.grad(loss, parameters, retain_graph=True, allow_unused=True)
            samples[name].append(torch.cat([(g if g is not None else torch.zeros_like(p)).flatten()
                                            for g, p in zip(gradients, parameters)]))
    statistics = {}
    for name, rows in samples.items():
        stacked = torch.stack(rows)
        mean, std = stacked.mean(dim=0), stacked.std(dim=0)
        t = mean.abs() / (std / batches**0.5 + 1e-30)
        statistics[name] = {"norm_per_batch": float(stacked.norm(dim=1).mean()), "norm_of_mean": float(mean.norm()),
                            "median_t": float(t.median()), "share_t_over_3": float((t > 3).float().mean())}
    return statistics


def action_saturation(run_dir: Path, config: TrainConfig, meeting_m: float = 0.4) -> dict[str, float]:
    actor = load_checkpoint(run_dir / "checkpoints" / "latest").actor
    n = config.scenario.n_robots
    env = TeamEnv(config.scenario.name, n, 32, seed=7)
    batch = env.reset()
    every, meeting = [], []
    with torch.no_grad():
        for _ in range(200):
            output = actor(batch.states, batch.adjacency, deterministic=True)
            slope = 1.0 - torch.tanh(output.policy.mean).square()
            positions = batch.states[..., :2]
            nearest = (torch.cdist(positions, positions) + 1e9 * torch.eye(n)).min(dim=-1).values
            every.append(slope.flatten(0, 1))
            meeting.append(slope[nearest < meeting_m])
            batch = env.step(output.mean_action).next_start
    every_t, meeting_t = torch.cat(every), torch.cat(meeting)
    return {"all": float(every_t.mean()), "meeting": float(meeting_t.mean()), "meeting_robot_steps": len(meeting_t),
            "all_under_0.1": float((every_t < 0.1).float().mean()), "meeting_under_0.1": float((meeting_t < 0.1).float().mean())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--batches", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    add_out_argument(parser)
    args = parser.parse_args()
    torch.set_num_threads(1)
    record = BenchmarkRecord.from_arguments(__file__, __doc__, args.out)
    for run_dir in args.runs:
        torch.manual_seed(args.seed)
        config = run_config(run_dir)
        sac, buffer = restored_learner(run_dir, config)
        phi, slope = pair_energy_profile(sac)
        profile = record.table(f"{run_dir} (its state after {sac.updates} updates): the pair energy against the "
                               f"distance", ["", *(f"{d:.2f} m" for d in DISTANCES_M)])
        profile.row("phi (J)", *(f"{v:.1f}" for v in phi))
        profile.row("d phi / d d (J/m)", *(f"{v:.1f}" for v in slope))
        gradients = record.table(f"{run_dir}: the actor loss's gradient, {args.batches} replay batches of {BATCH_SIZE}",
                                 ["weights", "|g| per batch", "|mean g|", "median t", "share t > 3"])
        for name, row in gradient_statistics(sac, buffer, args.batches).items():
            gradients.row(name, f"{row['norm_per_batch']:.2e}", f"{row['norm_of_mean']:.2e}", f"{row['median_t']:.2f}",
                          f"{row['share_t_over_3']:.2f}")
        saturation = action_saturation(run_dir, config)
        gradients.note(f"tanh'(mu) mean: all {saturation['all']:.2f}, where robots meet {saturation['meeting']:.2f} "
                       f"({saturation['meeting_robot_steps']} robot-steps); axes under 0.1: all "
                       f"{saturation['all_under_0.1']:.2f}, meeting {saturation['meeting_under_0.1']:.2f}.")
    record.finish()

if __name__ == "__main__":
    main()

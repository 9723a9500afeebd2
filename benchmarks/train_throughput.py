"""Training throughput on this machine (issue: train pH-MARL on two CPU cores).

Prints, with the machine it ran on, for each architecture on robotarium_navigation with n robots:
- env steps/s: batched VMAS steps of all environments with policy actions (transitions/s beside it);
- SAC updates/s and the time of one update split into critic (its target included), actor and
  temperature (with the target-network update), median over the repeats;
for the appendix batch (1024) and the shipped recipe's batch (256).
REFERENCE.md section 1: the authors' update costs 0.60 s with the pH-MARL actor and 18.9 ms with the MLP
actor on this kind of machine (batch 1024, n = 4, 2 threads).

Usage: python benchmarks/train_throughput.py [--threads 2] [--robots 4] [--repeats 20] [--actors phmarl mlp msa gsa]
Run it on an idle machine: a second torch process on the two cores slows both several times over.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.machine import describe_machine  # noqa: E402
from controllers.actor import SquashedGaussianActor  # noqa: E402
from controllers.replay_buffer import ReplayBuffer, Transitions  # noqa: E402
from controllers.sac import SoftActorCritic  # noqa: E402
from controllers.training import policy_architecture  # noqa: E402
from controllers.training_config import SACConfig, ScenarioConfig, TrainConfig  # noqa: E402
from controllers.team_env import TeamEnv  # noqa: E402

SCENARIO = "robotarium_navigation"


def fill(buffer: ReplayBuffer, env: TeamEnv, steps: int) -> None:
    batch = env.reset()
    for _ in range(steps):
        actions = torch.rand(env.num_envs, env.n_robots, 2) * 2 - 1
        result = env.step(actions)
        buffer.add(Transitions(batch.states, batch.adjacency, actions, result.rewards, result.states, result.adjacency,
                               result.terminated, result.truncated))
        batch = result.next_start


def env_steps_per_s(actor: SquashedGaussianActor, env: TeamEnv, steps: int) -> float:
    batch = env.reset()
    started = time.perf_counter()
    for _ in range(steps):
        with torch.no_grad():
            actions = actor(batch.states, batch.adjacency).action
        batch = env.step(actions).next_start
    return steps / (time.perf_counter() - started)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--robots", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--actors", nargs="+", default=["phmarl", "mlp", "msa", "gsa"], choices=["phmarl", "mlp", "msa", "gsa"])
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"machine: {describe_machine()}; torch {torch.__version__} with {torch.get_num_threads()} threads")
    print(f"scenario {SCENARIO}, n = {args.robots}; medians over {args.repeats} updates")
    print(f"{'actor':>7} {'envs':>5} {'batch':>6} {'env steps/s':>12} {'updates/s':>10} {'critic ms':>10} {'actor ms':>9} {'temp ms':>8}")
    for kind in args.actors:
        for num_envs, batch_size in ((96, 1024), (32, 256)):
            config = TrainConfig(scenario=ScenarioConfig(name=SCENARIO, n_robots=args.robots),
                                 sac=SACConfig(num_envs=num_envs, batch_size=batch_size))
            architecture = policy_architecture(config)
            if kind in ("mlp", "msa"):
                architecture = architecture.__class__(**{**architecture.__dict__, "kind": kind, "n_robots": args.robots})
            else:
                architecture = architecture.__class__(**{**architecture.__dict__, "kind": kind})
            torch.manual_seed(0)
            actor = SquashedGaussianActor(architecture)
            sac = SoftActorCritic(actor, args.robots, config.sac)
            env = TeamEnv(SCENARIO, args.robots, num_envs, seed=0)
            buffer = ReplayBuffer(100_000, args.robots, architecture.token_dim)
            fill(buffer, env, max(2, 2 * batch_size // num_envs))
            steps_per_s = env_steps_per_s(actor, env, 50)
            for _ in range(3):
                sac.update(buffer.sample(batch_size))
            runs = [sac.update(buffer.sample(batch_size)) for _ in range(args.repeats)]
            critic = statistics.median(r.critic_s for r in runs)
            actor_s = statistics.median(r.actor_s for r in runs)
            temperature = statistics.median(r.temperature_s for r in runs)
            per_update = critic + actor_s + temperature
            print(f"{kind:>7} {num_envs:>5} {batch_size:>6} {steps_per_s:>12.0f} {1 / per_update:>10.1f} "
                  f"{1000 * critic:>10.1f} {1000 * actor_s:>9.1f} {1000 * temperature:>8.2f}", flush=True)
    print("(transitions/s = env steps/s x envs)")


if __name__ == "__main__":
    main()

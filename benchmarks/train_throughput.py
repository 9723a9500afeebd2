"""Training throughput on this machine, the path before the compiled one beside it (issue: training several times faster).

Prints, with the machine it ran on, for each architecture on robotarium_navigation with n robots, and for
each path:
- ``eager``: the written reverse pass of dH/dx (controllers/phmarl_policy.py), eager, K = max |N^i| slots,
  two actor passes per update;
- ``compiled``: the same, on padded neighbourhoods (K = n), through torch.compile (``run.compile``);
- ``new``: compiled, with one actor pass per update (``sac.shared_next_state_pass``): the trainer's default;
the env steps/s of collection (every environment stepped with the policy's sampled actions), SAC updates/s
and the time of one update split into critic (its target included), actor and temperature (with the
target-network update; with the shared pass the actor's forward is in the critic's part), medians over the
repeats, the paths' updates interleaved on the same batches, for the appendix batch (1024, 96 envs) and the shipped
recipes' batch (256, 32 envs). The compiled path also prints its warm-up (compilation) time and how many
graphs were compiled after warm-up, over every path's updates, while the neighbourhoods changed with
every batch (should be 0).
REFERENCE.md section 1: the authors' update costs 0.60 s with the pH-MARL actor and 18.9 ms with the MLP
actor on this kind of machine (batch 1024, n = 4, 2 threads).

The trainer before the written dH/dx (autograd's double backward, eager) was measured beside these paths in
one run, then deleted (docs/findings/training-speed.md); to measure it again, run this file's version of commit
9e988d9 (which still has that path, as ``before``) from a worktree of that commit.

Usage: python benchmarks/train_throughput.py [--threads 2] [--robots 4] [--repeats 20] [--actors phmarl mlp msa gsa]
       [--paths eager compiled new] [--out RUN_DIR]
Run it on an idle machine: a second torch process on the two cores slows both several times over.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from configuration.benchmark_record import BenchmarkRecord, add_out_argument  # noqa: E402
from controllers.actor import SquashedGaussianActor  # noqa: E402
from training.replay_buffer import ReplayBuffer, Transitions  # noqa: E402
from training.sac import SoftActorCritic  # noqa: E402
from training.loop import policy_architecture  # noqa: E402
from training.training_config import SACConfig, ScenarioConfig, TrainConfig  # noqa: E402
from training.team_env import TeamEnv  # noqa: E402

SCENARIO = "robotarium_navigation"
PATHS = {"eager": ({"compiled": False}, {"shared_next_state_pass": False}),
         "compiled": ({"compiled": True}, {"shared_next_state_pass": False}),
         "new": ({"compiled": True}, {"shared_next_state_pass": True})}
"""path -> (how SoftActorCritic runs, the SAC config's fields): "new" is the trainer's default; "eager" and "compiled"
are the steps towards it (the written dH/dx alone, then compiled, with two passes)."""


def fill(buffer: ReplayBuffer, env: TeamEnv, steps: int) -> None:
    batch = env.reset()
    for _ in range(steps):
        actions = torch.rand(env.num_envs, env.n_robots, 2) * 2 - 1
        result = env.step(actions)
        buffer.add(Transitions(batch.states, batch.adjacency, actions, result.rewards, result.states, result.adjacency,
                               result.terminated, result.truncated))
        batch = result.next_start


def env_steps_per_s(sac: SoftActorCritic, env: TeamEnv, steps: int) -> float:
    batch = env.reset()
    with torch.no_grad():
        batch = env.step(sac.sample(batch.states, batch.adjacency).action).next_start  # warm-up (compiles)
        started = time.perf_counter()
        for _ in range(steps):
            batch = env.step(sac.sample(batch.states, batch.adjacency).action).next_start
    return steps / (time.perf_counter() - started)


def compiled_graphs() -> int:
    from torch._dynamo.utils import counters

    return int(counters["stats"]["unique_graphs"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--robots", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--actors", nargs="+", default=["phmarl", "mlp", "msa", "gsa"], choices=["phmarl", "mlp", "msa", "gsa"])
    parser.add_argument("--paths", nargs="+", default=list(PATHS), choices=list(PATHS))
    add_out_argument(parser)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    record = BenchmarkRecord.from_arguments(__file__, __doc__, args.out)
    table = record.table(f"SAC on {SCENARIO}, n = {args.robots}, torch {torch.__version__} with "
                         f"{torch.get_num_threads()} threads, medians over {args.repeats} updates",
                         ["actor", "path", "envs", "batch", "env steps/s", "updates/s", "critic ms", "actor ms",
                          "temperature ms", "warm-up s (graphs)", "recompiles after warm-up"])
    for kind in args.actors:
        for num_envs, batch_size in ((96, 1024), (32, 256)):
            config = TrainConfig(scenario=ScenarioConfig(name=SCENARIO, n_robots=args.robots),
                                 sac=SACConfig(num_envs=num_envs, batch_size=batch_size))
            architecture = policy_architecture(config)
            extra = {"n_robots": args.robots} if kind in ("mlp", "msa") else {}
            architecture = architecture.__class__(**{**architecture.__dict__, "kind": kind, **extra})
            env = TeamEnv(SCENARIO, args.robots, num_envs, seed=0)
            buffer = ReplayBuffer(100_000, args.robots, architecture.token_dim)
            fill(buffer, env, max(2, 2 * batch_size // num_envs))
            learners = {}
            for path in args.paths:
                how, sac_fields = PATHS[path]
                torch.manual_seed(0)
                actor = SquashedGaussianActor(architecture)
                sac = SoftActorCritic(actor, args.robots, dataclasses.replace(config.sac, **sac_fields), **how)
                graphs_before = compiled_graphs()
                started = time.perf_counter()
                steps_per_s = env_steps_per_s(sac, env, 50)
                for _ in range(2):
                    sac.update(buffer.sample(batch_size))
                warm_up = (time.perf_counter() - started, compiled_graphs() - graphs_before)
                learners[path] = (sac, steps_per_s, warm_up, [])
            graphs_warm = compiled_graphs()
            for _ in range(args.repeats):  # interleaved, so that the machine's drift hits every path alike
                batch = buffer.sample(batch_size)
                for sac, _, _, runs in learners.values():
                    runs.append(sac.update(batch))
            recompiles = compiled_graphs() - graphs_warm
            for path, (sac, steps_per_s, (warm_up_s, graphs), runs) in learners.items():
                critic = statistics.median(r.critic_s for r in runs)
                actor_s = statistics.median(r.actor_s for r in runs)
                temperature = statistics.median(r.temperature_s for r in runs)
                per_update = statistics.median(r.critic_s + r.actor_s + r.temperature_s for r in runs)
                compiled = PATHS[path][0]["compiled"]
                table.row(kind, path, num_envs, batch_size, f"{steps_per_s:.0f}", f"{1 / per_update:.1f}",
                          f"{1000 * critic:.1f}", f"{1000 * actor_s:.1f}", f"{1000 * temperature:.2f}",
                          f"{warm_up_s:.0f} ({graphs})" if compiled else "-", recompiles if compiled else "-")
    table.note("Transitions/s = env steps/s x envs.")
    record.finish()


if __name__ == "__main__":
    main()

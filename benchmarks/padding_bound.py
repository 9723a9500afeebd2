"""At most what removing the padding could gain: the compiled SAC update at K = 4 slots against K = 2 (issue: training
several times faster).

The trainer pads every neighbourhood to K = n slots (n = 4 here) so that compiled graphs never see a new shape, while a
robot has about 1.8 of them filled at r_comm 0.75 m (itself included). This times the compiled update of the
robotarium_navigation trainer, n = 4, on the same replay batches three ways, interleaved:
- the real graph, padded to K = 4 (the trainer as it is);
- every batch's graph replaced by two pairs (0-1, 2-3), laid out with K = 2 slots: the work of a perfectly unpadded
  layout with 2 slots a robot, a little more than the real graph's mean;
- the same pairs padded to K = 4: whether the graph's content (rather than K) changes the time.
Prints the machine, the mean filled slots of the real graph and the median update time of each (ms).

Usage: python benchmarks/padding_bound.py [--threads 2] [--repeats 15] [--out RUN_DIR]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from configuration.benchmark_record import BenchmarkRecord, add_out_argument  # noqa: E402
from benchmarks.train_throughput import SCENARIO, fill  # noqa: E402
from controllers.actor import SquashedGaussianActor  # noqa: E402
from training.replay_buffer import ReplayBuffer, Transitions  # noqa: E402
from training.sac import SoftActorCritic  # noqa: E402
from training.team_env import TeamEnv  # noqa: E402
from training.loop import policy_architecture  # noqa: E402
from training.training_config import SACConfig, ScenarioConfig, TrainConfig  # noqa: E402

ROBOTS = 4


def pairs_graph() -> torch.Tensor:
    """(n, n) bool: robots 0-1 and 2-3 neighbours, self loops."""
    graph = torch.eye(ROBOTS, dtype=torch.bool)
    for i, j in ((0, 1), (2, 3)):
        graph[i, j] = graph[j, i] = True
    return graph


def with_graph(batch: Transitions, graph: torch.Tensor) -> Transitions:
    adjacency = graph.expand(batch.adjacency.shape).clone()
    return dataclasses.replace(batch, adjacency=adjacency, next_adjacency=adjacency.clone())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=15)
    add_out_argument(parser)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    record = BenchmarkRecord.from_arguments(__file__, __doc__, args.out)
    table = record.table(f"One SAC update on {SCENARIO}, n = {ROBOTS}, by neighbourhood layout, torch {torch.__version__} "
                         f"with {torch.get_num_threads()} threads, median of {args.repeats}",
                         ["batch", "mean filled slots of the real graph", "real graph, K = 4 (ms)", "pairs, K = 2 (ms)",
                          "pairs, K = 4 (ms)"])
    for num_envs, batch_size in ((96, 1024), (32, 256)):
        config = TrainConfig(scenario=ScenarioConfig(name=SCENARIO, n_robots=ROBOTS),
                             sac=SACConfig(num_envs=num_envs, batch_size=batch_size))
        architecture = policy_architecture(config)
        env = TeamEnv(SCENARIO, ROBOTS, num_envs, seed=0)
        buffer = ReplayBuffer(100_000, ROBOTS, architecture.token_dim)
        fill(buffer, env, max(2, 2 * batch_size // num_envs))
        torch.manual_seed(0)
        sac = SoftActorCritic(SquashedGaussianActor(architecture), ROBOTS, config.sac, compiled=True)
        pairs = pairs_graph()
        layouts = {"real graph, K = 4": (lambda b: b, True), "pairs, K = 2": (lambda b: with_graph(b, pairs), False),
                   "pairs, K = 4": (lambda b: with_graph(b, pairs), True)}

        def update_s(batch: Transitions, padded: bool) -> float:
            sac.padded = padded  # K = n slots, or K = max |N^i| of the batch (2 for the pairs)
            stats = sac.update(batch)
            return stats.critic_s + stats.actor_s + stats.temperature_s

        times: dict[str, list[float]] = {name: [] for name in layouts}
        for repeat in range(args.repeats + 2):  # the first two compile
            batch = buffer.sample(batch_size)
            for name, (layout, padded) in layouts.items():
                seconds = update_s(layout(batch), padded)
                if repeat >= 2:
                    times[name].append(seconds)
        filled = float(buffer.sample(batch_size).adjacency.sum(dim=-1).float().mean())
        table.row(batch_size, f"{filled:.2f}", *(f"{1000 * statistics.median(t):.1f}" for t in times.values()))
    record.finish()


if __name__ == "__main__":
    main()

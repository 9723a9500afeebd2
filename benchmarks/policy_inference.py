"""Policy inference speed on this machine (issue: the policy in three implementations).

Prints, with the machine it ran on:
- the numpy runtime's time per robot per tick, all three rounds (neighbourhood terms with the reverse
  pass for dH/dx, port blocks, action), for neighbourhood sizes |N| = 1, 2, 4, 8, 16;
  target: under 0.5 ms for |N| <= 8;
- the batched torch policy's forward + dH/dx for 96 environments x n = 4, 16, 64 robots (r_comm 0.45 m,
  positions uniform in [-1, 1]^2), for inference (no graph) and for training (create_graph=True);
  target: inference under 5 ms for 96 x 4.

Usage: python benchmarks/policy_inference.py [--threads 2] [--repeats 200] [--out RUN_DIR]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from configuration.benchmark_record import BenchmarkRecord, add_out_argument  # noqa: E402
from controllers.actor import SquashedGaussianActor  # noqa: E402
from controllers.architecture import PolicyArchitecture  # noqa: E402
from controllers.checkpoint import WEIGHTS_FILE, save_checkpoint  # noqa: E402
from controllers.neighbourhood import adjacency_from_positions  # noqa: E402
from controllers.numpy_runtime import PolicyRuntime  # noqa: E402
from controllers.three_rounds import RobotRounds, team_rounds  # noqa: E402


def median_seconds(function, repeats: int, warmup: int = 3) -> float:
    for _ in range(warmup):
        function()
    samples = []
    for _ in range(repeats):
        started = time.perf_counter()
        function()
        samples.append(time.perf_counter() - started)
    return statistics.median(samples)


def numpy_per_robot_tick(runtime: PolicyRuntime, neighbourhood: int, repeats: int) -> float:
    """Robot 0's three rounds in a fully connected team of ``neighbourhood``, replaying the messages it received."""
    rng = np.random.default_rng(neighbourhood)
    states = np.concatenate([rng.uniform(-0.3, 0.3, (neighbourhood, 2)), rng.normal(0, 0.3, (neighbourhood, 2)),
                             rng.uniform(-1, 1, (neighbourhood, 2))], axis=1)
    inbox: dict[int, dict[int, object]] = {1: {}, 2: {}, 3: {}}

    def record(round_index: int, sender: int, receiver: int, payload: object) -> object:
        if receiver == 0:
            inbox[round_index][sender] = payload
        return payload

    team_rounds(runtime, states, np.ones((neighbourhood, neighbourhood), dtype=bool), deliver=record)
    robot = RobotRounds(runtime, 0)

    def tick() -> None:
        robot.round1_message(states[0])
        robot.round2_messages(inbox[1])
        robot.round3_message(inbox[2])
        runtime.squash(robot.mean_action(inbox[3]))

    return median_seconds(tick, repeats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2, help="torch intra-op threads")
    parser.add_argument("--repeats", type=int, default=200)
    add_out_argument(parser)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    actor = SquashedGaussianActor(PolicyArchitecture())
    with tempfile.TemporaryDirectory() as folder:
        save_checkpoint(folder, actor)
        runtime = PolicyRuntime.load(Path(folder) / WEIGHTS_FILE)

    record = BenchmarkRecord.from_arguments(__file__, __doc__, args.out)
    numpy_table = record.table(f"numpy runtime {np.__version__}, one robot, all three rounds, default architecture "
                               f"(Appendix A), median", ["|N|", "ms per robot per tick", "target < 0.5 ms"])
    for neighbourhood in (1, 2, 4, 8, 16):
        ms = 1e3 * numpy_per_robot_tick(runtime, neighbourhood, args.repeats)
        numpy_table.row(neighbourhood, f"{ms:.3f}", "-" if neighbourhood > 8 else ("met" if ms < 0.5 else "MISSED"))

    torch_table = record.table(f"batched torch {torch.__version__} policy ({args.threads} threads), forward + dH/dx, "
                               f"96 environments, r_comm 0.45 m in [-1, 1]^2, float32, median",
                               ["robots", "inference ms", "training (create_graph) ms", "target < 5 ms"])
    for n_robots in (4, 16, 64):
        positions = torch.rand(96, n_robots, 2) * 2 - 1
        states = torch.cat([positions, 0.3 * torch.randn(96, n_robots, 2), torch.rand(96, n_robots, 2) * 2 - 1], dim=-1)
        adjacency = adjacency_from_positions(positions, 0.45)
        repeats = max(3, args.repeats // (10 if n_robots <= 4 else 40 if n_robots <= 16 else 200))
        ms = {create_graph: 1e3 * median_seconds(lambda: actor.mean(states, adjacency, create_graph=create_graph),
                                                 repeats, warmup=2) for create_graph in (False, True)}
        verdict = "-" if n_robots != 4 else ("met" if ms[False] < 5 else "MISSED")
        torch_table.row(n_robots, f"{ms[False]:.2f}", f"{ms[True]:.2f}", verdict)
    record.finish()

if __name__ == "__main__":
    main()

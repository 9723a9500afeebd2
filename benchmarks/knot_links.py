"""How often the thinned interaction graph leaves a robot unlinked from the one beside it, and what a pair energy on it
does in a knot, against the same weights' pair energy over every robot heard.

    .venv/bin/python benchmarks/knot_links.py [--checkpoint DIR] [--seeds 145 147 153] [--out RUN_DIR]

The checkpoint runs twice per seed, its weights unchanged: with ``architecture.pair_energy_graph = "linked"`` (its
pair energy summed over its thinned-graph neighbours) and ``"heard"`` (over every robot it hears), each a transfer
of the checkpoint that changes only that field (docs/findings/keeping-apart.md, "A graph that drops the robot beside
you"). Fast mode, kinematic world, n = 16, perfect messages, no certificate, 1800 ticks of 0.033 s; the default seeds
are three of the layouts where the recipe's trainings jammed on the linked graph (seeds the studies do not use).
Printed per run: the too-close pair-ticks (< 0.135 m, the Robotarium's count) and the longest stretch too close; of
the robot-ticks (every third tick) where another robot is within ``CLOSE_M``, the share with that robot not linked on
the thinned graph, decided from the positions each robot observes as ``controllers.numpy_runtime.linked_neighbours``
decides it; and the most links a robot of a too-close pair had.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents.fast_run import run_fast  # noqa: E402
from agents.launcher import load_experiment  # noqa: E402
from configuration.benchmark_record import BenchmarkRecord, add_out_argument  # noqa: E402
from controllers.checkpoint import load_checkpoint  # noqa: E402
from controllers.numpy_runtime import linked_neighbours  # noqa: E402
from controllers.transfer import write_transferred_checkpoint  # noqa: E402
from controllers.unicycle_mapping import projected_points  # noqa: E402
from world.accounting import too_close_matrix  # noqa: E402

ROBOTS = 16
TICKS = 1800
CLOSE_M = 0.2
SAMPLE_EVERY = 3
DEFAULT_SEEDS = (145, 147, 153)
DEFAULT_CHECKPOINT = Path("checkpoints/robotarium_learned_heard_pairs")
PAIR_ENERGY_GRAPHS = ("linked", "heard")


def on_graph(checkpoint: Path, pair_energy_graph: str, folder: Path) -> Path:
    """``checkpoint`` with only its pair energy's graph changed, written under ``folder``."""
    return write_transferred_checkpoint(checkpoint, folder / pair_energy_graph, "robotarium_navigation_native", None, None,
                                        None, {"pair_energy_graph": pair_energy_graph})


def observed_links(poses: np.ndarray, observed_point_m: float, r_comm_m: float) -> list[set[int]]:
    """Each robot's thinned-graph neighbours at one tick, from the points it observes (``observed_point_m`` ahead)."""
    points = projected_points(poses, observed_point_m)
    links = []
    for i in range(len(points)):
        distance = np.linalg.norm(points - points[i], axis=1)
        heard = [j for j in range(len(points)) if j != i and distance[j] < r_comm_m]
        rows = linked_neighbours(np.array([points[i], *points[heard]]), r_comm_m)
        links.append({heard[row - 1] for row in rows})
    return links


def knot_figures(poses: np.ndarray, observed_point_m: float, r_comm_m: float) -> tuple[float | None, int]:
    """(share of close robot-ticks unlinked, None where no robot came within CLOSE_M of another; the most links of a
    robot in a too-close pair) over (T, n, 3) poses."""
    close_pairs = unlinked = most_links = 0
    too_close = too_close_matrix(poses)
    for tick in range(0, len(poses), SAMPLE_EVERY):
        links = observed_links(poses[tick], observed_point_m, r_comm_m)
        distance = np.linalg.norm(poses[tick, :, None, :2] - poses[tick, None, :, :2], axis=-1)
        for i in range(len(links)):
            near = [j for j in np.flatnonzero(distance[i] < CLOSE_M) if j != i]
            close_pairs += len(near)
            unlinked += sum(j not in links[i] for j in near)
        for i, j in np.argwhere(too_close[tick]):
            most_links = max(most_links, len(links[i]), len(links[j]))
    return (unlinked / close_pairs if close_pairs else None), most_links


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, default=DEFAULT_CHECKPOINT)
    parser.add_argument("--seeds", type=int, nargs="+", default=list(DEFAULT_SEEDS))
    add_out_argument(parser)
    args = parser.parse_args()
    record = BenchmarkRecord.from_arguments(__file__, __doc__, args.out)
    table = record.table(f"{args.checkpoint}'s weights at n = {ROBOTS}, kinematic world, perfect messages, no certificate "
                         f"(59.4 s)", ["pair energy over", "seed", "success", "too-close pair-ticks",
                                       "longest too close (s)", f"robots within {CLOSE_M} m unlinked",
                                       "most links in a too-close pair"])
    with tempfile.TemporaryDirectory() as scratch:
        for graph in PAIR_ENERGY_GRAPHS:
            folder = on_graph(args.checkpoint, graph, Path(scratch))
            architecture = load_checkpoint(folder).architecture
            for seed in args.seeds:
                config, _ = load_experiment(None, {"checkpoint": str(folder), "robots": ROBOTS, "profile": "perfect",
                                                   "seed": seed, "barrier_certificate": False,
                                                   "world": {"backend": "kinematic", "ticks": TICKS}})
                poses: list[np.ndarray] = []
                metrics = run_fast(config, pose_log=poses)
                share, most_links = knot_figures(np.array(poses), architecture.observed_point_m, config.r_comm_m)
                table.row(graph, str(seed), f"{metrics['success_rate']:.2f}", str(metrics["collisions"]),
                          f"{metrics['longest_too_close_s']:.1f}", "-" if share is None else f"{share:.2f}",
                          "-" if not metrics["collisions"] else str(most_links))
    record.finish()


if __name__ == "__main__":
    main()

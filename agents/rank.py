"""Rank the checkpoints of a finished study by one team figure, and say how far a second study ranks them alike.

A screen runs many checkpoints (a training's kept steps, several training seeds) on the same cells; this module
orders them by one figure of one slice (team size, impairment profile, certificate on or off) and picks the best
among those that reach a success floor. Given a second study of the same checkpoints (another world, other seeds),
it reports Spearman's rank correlation between the two orderings, over the checkpoints both ran, so that a cheap
screen (the kinematic world) can be trusted to pick for a costly one (PyBullet) only as far as it was measured to.

It reads the cells a study folder holds (``cells/*.json``, written by :mod:`agents.sweep`) and knows nothing of how
they were run.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agents.sweep import runs_and_mean

HIGHER_IS_BETTER = frozenset({"success_rate", "min_separation_m"})
"""Team figures where more is better; for every other (too-close pair-ticks, time to goal, ...) less is."""


@dataclass(frozen=True)
class Slice:
    """The cells a ranking reads: one team size, one impairment profile, certificate on or off."""

    robots: int
    profile: str = "perfect"
    barrier_certificate: bool = False


@dataclass(frozen=True)
class RankedCheckpoint:
    checkpoint: str
    runs: int
    value: float
    """The figure's mean over the runs."""
    success_rate: float
    """Mean over the runs of the team's success rate."""
    seeds: tuple[int, ...]


def slice_runs(folder: Path, where: Slice, metric: str) -> dict[str, dict[int, dict]]:
    """{checkpoint: {seed: metrics}} of the finished cells of ``folder`` in ``where``; a clear error when none are."""
    cells = sorted((Path(folder) / "cells").glob("*.json"))
    if not cells:
        raise FileNotFoundError(f"{folder}: no finished cells (cells/*.json): is it the folder of phmarl sweep?")
    runs: dict[str, dict[int, dict]] = {}
    seen: set[tuple] = set()
    for path in cells:
        entry = json.loads(path.read_text())
        cell, metrics = entry["cell"], entry["metrics"]
        here = (cell["robots"], cell["profile_label"], cell.get("barrier_certificate", True))
        seen.add(here)
        if cell.get("parameter_value") is not None or here != (where.robots, where.profile, where.barrier_certificate):
            continue
        if metric not in metrics:
            raise ValueError(f"metric: {metric!r} is not a team figure of these cells "
                             f"(they have {', '.join(sorted(k for k, v in metrics.items() if isinstance(v, (int, float))))})")
        runs.setdefault(cell["checkpoint"], {})[cell["seed"]] = metrics
    if not runs:
        have = ", ".join(f"robots {n} profile {p} certificate {'on' if c else 'off'}" for n, p, c in sorted(seen))
        raise ValueError(f"{folder}: no cells with robots {where.robots}, profile {where.profile!r}, certificate "
                         f"{'on' if where.barrier_certificate else 'off'} (it has: {have})")
    return runs


def merged_slice_runs(folders: list[Path], where: Slice, metric: str) -> dict[str, dict[int, dict]]:
    """The cells of ``where`` from several study folders taken as one study (a checkpoint's seed found twice: the
    first folder's); folders without such cells are passed over, and an error names them all when none has any."""
    merged: dict[str, dict[int, dict]] = {}
    passed_over = []
    for folder in folders:
        try:
            found = slice_runs(folder, where, metric)
        except ValueError as error:
            passed_over.append(str(error))
            continue
        for checkpoint, by_seed in found.items():
            mine = merged.setdefault(checkpoint, {})
            mine.update({seed: m for seed, m in by_seed.items() if seed not in mine})
    if not merged:
        raise ValueError("; ".join(passed_over))
    return merged


def rank_checkpoints(runs: dict[str, dict[int, dict]], metric: str) -> list[RankedCheckpoint]:
    """The checkpoints best first by the mean of ``metric`` over their runs; ties keep their names' order."""
    ranked = []
    for checkpoint, by_seed in runs.items():
        seeds = sorted(by_seed)
        ranked.append(RankedCheckpoint(checkpoint, len(seeds), runs_and_mean([by_seed[s][metric] for s in seeds])[1],
                                       runs_and_mean([by_seed[s]["success_rate"] for s in seeds])[1], tuple(seeds)))
    sign = -1.0 if metric in HIGHER_IS_BETTER else 1.0
    return sorted(ranked, key=lambda r: (math.isnan(r.value), sign * r.value if not math.isnan(r.value) else 0.0,
                                         r.checkpoint))


def pick(ranked: list[RankedCheckpoint], min_success: float) -> RankedCheckpoint | None:
    """The best-ranked checkpoint whose success rate reaches ``min_success``; None if none does."""
    return next((r for r in ranked if r.success_rate >= min_success), None)


def average_ranks(values: np.ndarray) -> np.ndarray:
    """Ranks 1..n of ``values``, tied values given the mean of the ranks they span (as Spearman's rho needs)."""
    values = np.asarray(values, dtype=float)
    order = np.argsort(values, kind="mergesort")
    ranks = np.empty(len(values))
    sorted_values = values[order]
    start = 0
    while start < len(values):
        end = start
        while end + 1 < len(values) and sorted_values[end + 1] == sorted_values[start]:
            end += 1
        ranks[order[start:end + 1]] = (start + end) / 2.0 + 1.0
        start = end + 1
    return ranks


def spearman_rho(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman's rank correlation: Pearson's correlation of the average ranks; NaN when either side is constant or
    fewer than three pairs are given."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if len(a) != len(b):
        raise ValueError(f"spearman_rho: {len(a)} values against {len(b)}")
    if len(a) < 3:
        return float("nan")
    ra, rb = average_ranks(a), average_ranks(b)
    if ra.std() == 0.0 or rb.std() == 0.0:
        return float("nan")
    return float(np.corrcoef(ra, rb)[0, 1])


@dataclass(frozen=True)
class Agreement:
    checkpoints: tuple[str, ...]
    """Those both studies ran on common seeds, in the first study's order."""
    first: tuple[float, ...]
    second: tuple[float, ...]
    rho: float
    """Spearman's rank correlation of the two studies' means over ``checkpoints``."""
    seeds_paired: bool
    """True: each checkpoint's two means are over the same seeds (the studies share seeds); False: over each study's
    own."""


def agreement(first: dict[str, dict[int, dict]], second: dict[str, dict[int, dict]], metric: str) -> Agreement:
    """How far two studies rank their common checkpoints alike by ``metric``, on the seeds both ran where they share
    some, else each on its own."""
    common = sorted(set(first) & set(second))
    if not common:
        raise ValueError("the two studies have no checkpoint in common (a checkpoint is named by its folder)")
    shared = {c: set(first[c]) & set(second[c]) for c in common}
    paired = all(shared[c] for c in common)

    def means(runs: dict[str, dict[int, dict]]) -> dict[str, float]:
        return {c: runs_and_mean([runs[c][s][metric] for s in sorted(shared[c] if paired else runs[c])])[1] for c in common}

    mine, theirs = means(first), means(second)
    order = [r.checkpoint for r in rank_checkpoints({c: first[c] for c in common}, metric)]
    a, b = tuple(mine[c] for c in order), tuple(theirs[c] for c in order)
    return Agreement(tuple(order), a, b, spearman_rho(np.array(a), np.array(b)), paired)


def ranking_text(ranked: list[RankedCheckpoint], metric: str, picked: RankedCheckpoint | None,
                 min_success: float, against: Agreement | None = None) -> str:
    """The ranking as an aligned table, the pick, and with ``against`` the second study's figure and rho."""
    width = max(len(r.checkpoint) for r in ranked)
    theirs = dict(zip(against.checkpoints, against.second)) if against else {}
    head = f"{'rank':>4}  {'checkpoint':<{width}}  {'runs':>4}  {metric:>12}  {'success':>7}"
    lines = [head + (f"  {'second study':>12}" if against else "")]
    for place, r in enumerate(ranked, 1):
        line = f"{place:>4}  {r.checkpoint:<{width}}  {r.runs:>4}  {r.value:>12.3f}  {r.success_rate:>7.3f}"
        if against:
            line += f"  {theirs[r.checkpoint]:>12.3f}" if r.checkpoint in theirs else f"  {'-':>12}"
        lines.append(line)
    lines.append(f"picked (best {metric} with success >= {min_success:g}): "
                 f"{picked.checkpoint if picked else 'none reaches the floor'}")
    if against:
        seeds = ("the seeds both ran, the second study's column too" if against.seeds_paired
                 else "each study's own seeds")
        lines.append(f"Spearman's rho against the second study over {len(against.checkpoints)} checkpoints "
                     f"({seeds}): {against.rho:.3f}")
    return "\n".join(lines)

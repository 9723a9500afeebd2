"""Ranking a finished study's checkpoints, picking above a success floor, and two studies' rank agreement."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from agents.cli import main
from agents.rank import Slice, agreement, average_ranks, merged_slice_runs, pick, rank_checkpoints, slice_runs, spearman_rho
from agents.sweep import load_study, run_study
from controllers.checkpoint import save_checkpoint
from tests.conftest import ROBOTARIUM_DYNAMICS, random_actor

METRIC = "travel_distance_mean_m"
"""Continuous, so three random policies give three different means."""


@pytest.fixture(scope="module")
def study_folder(tmp_path_factory) -> Path:
    """A real study, kinematic world: three random policies, 3 robots, perfect messages, certificate off, 3 seeds."""
    root = tmp_path_factory.mktemp("rank")
    checkpoints = []
    for seed in (4, 5, 6):
        folder = root / f"policy{seed}"
        save_checkpoint(folder, random_actor(seed=seed, **ROBOTARIUM_DYNAMICS))
        checkpoints.append(str(folder))
    path = root / "study.toml"
    path.write_text(f'name = "rank"\ncheckpoints = {json.dumps(checkpoints)}\nrobots = [3]\nprofiles = ["perfect"]\n'
                    'seeds = 3\nworkers = 1\nbarrier_certificates = [false]\n[world]\nbackend = "kinematic"\nticks = 30\n')
    study, text = load_study(path)
    run_study(study, text, root / "out", out=open(os.devnull, "w"))
    return root / "out"


def cell_means(folder: Path, metric: str) -> dict[str, float]:
    """Each checkpoint's mean of ``metric``, straight from the cell files."""
    values: dict[str, list[float]] = {}
    for path in (folder / "cells").glob("*.json"):
        entry = json.loads(path.read_text())
        values.setdefault(entry["cell"]["checkpoint"], []).append(entry["metrics"][metric])
    return {c: sum(v) / len(v) for c, v in values.items()}


def test_spearman_rho_equals_scipys_with_and_without_ties():
    stats = pytest.importorskip("scipy.stats", reason="scipy is the independent Spearman implementation")
    rng = np.random.default_rng(0)
    for trial in range(20):
        a = rng.integers(0, 5, size=9).astype(float) if trial % 2 else rng.normal(size=9)
        b = rng.integers(0, 5, size=9).astype(float) if trial % 3 else rng.normal(size=9)
        assert spearman_rho(a, b) == pytest.approx(stats.spearmanr(a, b).statistic, abs=1e-12), (a, b)


def test_tied_values_share_the_mean_of_their_ranks():
    assert average_ranks(np.array([3.0, 1.0, 3.0, 2.0])).tolist() == [3.5, 1.0, 3.5, 2.0]


def test_checkpoints_are_ranked_by_their_mean_over_the_runs(study_folder):
    runs = slice_runs(study_folder, Slice(robots=3), METRIC)
    ranked = rank_checkpoints(runs, METRIC)
    means = cell_means(study_folder, METRIC)
    assert [r.checkpoint for r in ranked] == sorted(means, key=means.get)
    assert [r.value for r in ranked] == pytest.approx(sorted(means.values()))
    assert all(r.runs == 3 and r.seeds == (0, 1, 2) for r in ranked)


def test_success_rate_is_ranked_highest_first(study_folder):
    ranked = rank_checkpoints(slice_runs(study_folder, Slice(robots=3), "success_rate"), "success_rate")
    assert [r.value for r in ranked] == sorted((r.value for r in ranked), reverse=True)


def test_the_pick_is_the_best_ranked_checkpoint_that_reaches_the_success_floor(study_folder):
    ranked = rank_checkpoints(slice_runs(study_folder, Slice(robots=3), METRIC), METRIC)
    assert pick(ranked, 0.0) == ranked[0]
    floor = max(r.success_rate for r in ranked)
    assert pick(ranked, floor).success_rate == floor
    assert pick(ranked, floor + 0.01) is None


def test_a_slice_the_study_lacks_is_an_error_that_names_what_it_has(study_folder):
    with pytest.raises(ValueError, match=r"no cells with robots 8.*it has: robots 3 profile perfect certificate off"):
        slice_runs(study_folder, Slice(robots=8), METRIC)
    with pytest.raises(ValueError, match="certificate on"):
        slice_runs(study_folder, Slice(robots=3, barrier_certificate=True), METRIC)


def test_an_unknown_metric_is_an_error_that_lists_the_figures(study_folder):
    with pytest.raises(ValueError, match=r"metric: 'fastness'.*collisions"):
        slice_runs(study_folder, Slice(robots=3), "fastness")


def test_a_study_agrees_with_itself_and_with_its_ranking_reversed_not_at_all(study_folder):
    runs = slice_runs(study_folder, Slice(robots=3), METRIC)
    same = agreement(runs, runs, METRIC)
    assert same.rho == pytest.approx(1.0) and same.seeds_paired and len(same.checkpoints) == 3
    reversed_runs = {c: {s: dict(m, **{METRIC: -m[METRIC]}) for s, m in by_seed.items()} for c, by_seed in runs.items()}
    assert agreement(runs, reversed_runs, METRIC).rho == pytest.approx(-1.0)


def test_agreement_pairs_the_seeds_both_studies_ran(study_folder):
    runs = slice_runs(study_folder, Slice(robots=3), METRIC)
    fewer = {c: {0: by_seed[0]} for c, by_seed in runs.items()}
    result = agreement(runs, fewer, METRIC)
    assert result.seeds_paired
    assert dict(zip(result.checkpoints, result.first)) == {c: pytest.approx(by_seed[0][METRIC]) for c, by_seed in runs.items()}


def test_several_folders_make_one_second_study_and_a_folder_without_the_slice_is_passed_over(study_folder, tmp_path):
    other = tmp_path / "other"
    shutil.copytree(study_folder, other)
    for path in (other / "cells").glob("*_s0_*.json"):
        path.unlink()
    elsewhere = tmp_path / "elsewhere"
    (elsewhere / "cells").mkdir(parents=True)
    entry = json.loads(next((study_folder / "cells").glob("*.json")).read_text())
    entry["cell"]["robots"] = 8
    (elsewhere / "cells" / "x.json").write_text(json.dumps(entry))
    merged = merged_slice_runs([other, elsewhere, study_folder], Slice(robots=3), METRIC)
    assert {c: sorted(s) for c, s in merged.items()} == {c: [0, 1, 2] for c in cell_means(study_folder, METRIC)}
    with pytest.raises(ValueError, match="no cells with robots 3"):
        merged_slice_runs([elsewhere], Slice(robots=3), METRIC)


def test_the_rank_command_prints_the_pick_and_the_agreement(study_folder, capsys):
    assert main(["rank", str(study_folder), "--robots", "3", "--metric", METRIC, "--min-success", "0",
                 "--against", str(study_folder), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    means = cell_means(study_folder, METRIC)
    assert result["picked"] == min(means, key=means.get)
    assert result["against"]["rho"] == pytest.approx(1.0)


def test_the_rank_command_names_a_folder_that_is_no_study(tmp_path, capsys):
    assert main(["rank", str(tmp_path), "--robots", "3"]) == 2
    assert "no finished cells" in capsys.readouterr().err

"""Sweeps: fast mode equals the co-simulation, studies resume, bad study files name the key."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import pytest

from agents.fast_run import run_fast
from agents.launcher import load_experiment, run_cosim
from agents.sweep import load_study, run_study
from configuration import ConfigError
from controllers.checkpoint import save_checkpoint
from tests.conftest import ROBOTARIUM_DYNAMICS, patient_experiment, random_actor

COMPARED = ("success_rate", "collisions", "boundary_errors", "actuator_overruns", "deadline_misses",
            "travel_distance_mean_m", "final_distance_mean_m", "link_fates")


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("policy") / "checkpoint"
    save_checkpoint(folder, random_actor(seed=4, **ROBOTARIUM_DYNAMICS))
    return folder


def assert_same_metrics(fast: dict, full: dict, tolerance: float) -> None:
    for key in COMPARED:
        if isinstance(fast[key], float):
            assert fast[key] == pytest.approx(full[key], abs=tolerance), key
        else:
            assert fast[key] == full[key], key
    for a, b in zip(fast["per_robot"], full["per_robot"]):
        assert a["travel_distance_m"] == pytest.approx(b["travel_distance_m"], abs=tolerance)
        assert a["final_distance_m"] == pytest.approx(b["final_distance_m"], abs=tolerance)
        assert a["time_to_goal_s"] == b["time_to_goal_s"] and a["success"] == b["success"]


@pytest.mark.parametrize("robots", [4, pytest.param(8, marks=pytest.mark.integration)])
@pytest.mark.parametrize("profile", ["perfect", pytest.param("paper", marks=pytest.mark.integration)])
@pytest.mark.parametrize("seed", [0, pytest.param(1, marks=pytest.mark.integration), pytest.param(2, marks=pytest.mark.integration)])
def test_fast_mode_equals_the_multi_process_run_in_the_kinematic_world(tmp_path, checkpoint, robots, profile, seed):
    settings = {"checkpoint": str(checkpoint), "robots": robots, "profile": profile, "seed": seed, "backend": "kinematic",
                "ticks": 60, "record": False}
    patient = patient_experiment(tmp_path / "experiment")  # a late command on a busy machine would change the full run
    config, _ = load_experiment(patient, dict(settings))
    full = run_cosim(patient, dict(settings, run=f"agree-{robots}-{profile}-{seed}"), out=open(os.devnull, "w"), runs_root=tmp_path)
    assert_same_metrics(run_fast(config), full, tolerance=1e-6)


@pytest.mark.integration
def test_fast_mode_equals_the_multi_process_run_with_pybullet(tmp_path, checkpoint):
    settings = {"checkpoint": str(checkpoint), "robots": 4, "profile": "paper", "seed": 3, "backend": "pybullet",
                "ticks": 60, "record": False}
    patient = patient_experiment(tmp_path / "experiment")  # a late command on a busy machine would change the full run
    config, _ = load_experiment(patient, dict(settings))
    full = run_cosim(patient, dict(settings, run="agree-pybullet"), out=open(os.devnull, "w"), runs_root=tmp_path)
    assert_same_metrics(run_fast(config), full, tolerance=1e-6)  # PyBullet is deterministic for the same calls


def test_fast_mode_refuses_weights_that_are_not_the_checkpoints_pair(tmp_path, checkpoint):
    import shutil
    from controllers.robot_runtime import CheckpointMismatch
    swapped = tmp_path / "swapped"
    shutil.copytree(checkpoint, swapped)
    save_checkpoint(tmp_path / "other", random_actor(seed=5, **ROBOTARIUM_DYNAMICS))
    shutil.copy2(tmp_path / "other" / "weights.npz", swapped / "weights.npz")
    config, _ = load_experiment(None, {"checkpoint": str(swapped), "robots": 2, "backend": "kinematic", "ticks": 5,
                                       "record": False})
    with pytest.raises(CheckpointMismatch, match="SHA-256"):
        run_fast(config)


def write_study(tmp_path: Path, checkpoint: Path, extra: str = "") -> Path:
    path = tmp_path / "study.toml"
    path.write_text(f'name = "tiny"\ncheckpoints = ["{checkpoint}"]\nrobots = [2, 3]\nprofiles = ["perfect", "paper"]\n'
                    f'seeds = 2\nworkers = 1\n{extra}[world]\nbackend = "kinematic"\nticks = 30\n')
    return path


def test_study_writes_tidy_results_summary_and_plots(tmp_path, checkpoint):
    study, text = load_study(write_study(tmp_path, checkpoint))
    result = run_study(study, text, tmp_path / "out", out=open(os.devnull, "w"))
    assert result["finished"] == result["cells"] == 2 * 2 * 2
    lines = (tmp_path / "out" / "results.csv").read_text().splitlines()
    assert len(lines) == 1 + 2 * (2 + 3) * 2  # one row per run and robot
    assert lines[0].startswith("checkpoint,robots,profile,parameter_value,barrier_certificate,seed,")  # a run's whole cell
    for produced in ("study.toml", "summary.csv", "summary.md", "vs_team_size.png"):
        assert (tmp_path / "out" / produced).is_file(), produced
    assert {(row["profile"], row["robots"], row["runs"]) for row in result["summary"]} == {
        (p, n, 2) for p in ("perfect", "paper") for n in (2, 3)}
    assert all(line.startswith(f"| {checkpoint.name} |") for line in
               (tmp_path / "out" / "summary.md").read_text().splitlines()[2:]), "a row does not name its controller"


def test_time_to_goal_counts_a_robot_that_never_settles_at_the_horizon():
    import numpy as np
    from agents.metrics import team_metrics
    goals = np.array([[0.0, 0.0], [1.0, 0.0]])
    poses = np.zeros((11, 2, 3))
    poses[:, 1, 0] = 0.5  # robot 1 stays 0.5 m off its goal; robot 0 sits on its own from the start
    poses[:3, 0, 0] = 0.3  # ...from tick 3 on
    metrics = team_metrics(poses, goals, 0.1, {}, [], {})
    assert metrics["time_to_goal_censored"] == 1
    assert metrics["time_to_goal_arrived_mean_s"] == pytest.approx(0.3)
    assert metrics["time_to_goal_mean_s"] == pytest.approx((0.3 + 1.0) / 2)


def assert_resumes_without_rerunning(study, text: str, tmp_path: Path, kept: int) -> None:
    """Run the study, delete all but ``kept`` cells (as if it had stopped), run it again: only the rest run."""
    folder = tmp_path / "out"
    run_study(study, text, folder, out=open(os.devnull, "w"))
    cells = sorted((folder / "cells").glob("*.json"))
    stamps = {c.name: c.stat().st_mtime_ns for c in cells[:kept]}
    for cell in cells[kept:]:
        cell.unlink()
    log = tmp_path / "log.txt"
    with log.open("w") as out:
        run_study(study, text, folder, out=out)
    assert f"{kept} already done, {len(cells) - kept} to run" in log.read_text()
    assert {c.name: c.stat().st_mtime_ns for c in sorted((folder / "cells").glob("*.json"))[:kept]} == stamps


def test_interrupted_study_resumes_without_rerunning_finished_cells(tmp_path, checkpoint):
    study, text = load_study(write_study(tmp_path, checkpoint))
    assert_resumes_without_rerunning(study, text, tmp_path, kept=5)


@pytest.mark.integration
def test_parameter_sweep_writes_its_profiles_and_plot(tmp_path, checkpoint):
    extra = 'r_comm_m = 4.0\n[parameter]\nprofile = "paper"\nmodel = "bernoulli_loss"\nname = "probability"\nvalues = [0.0, 0.6]\n'
    study, text = load_study(write_study(tmp_path, checkpoint, extra))
    result = run_study(study, text, tmp_path / "out", out=open(os.devnull, "w"))
    assert result["cells"] == 2 * 4 * 2
    assert (tmp_path / "out" / "vs_parameter.png").is_file()
    high_loss = json.loads(next((tmp_path / "out" / "cells").glob("*probability-0.6_s0.json")).read_text())
    no_loss = json.loads(next((tmp_path / "out" / "cells").glob("*probability-0_s0.json")).read_text())
    assert high_loss["metrics"]["link_fates"]["dropped"] > no_loss["metrics"]["link_fates"].get("dropped", 0)


def test_a_malformed_study_names_the_key(tmp_path, checkpoint):
    bad = write_study(tmp_path, checkpoint, 'mode = "turbo"\n')
    with pytest.raises(ConfigError, match="mode"):
        load_study(bad)
    bad.write_text(f'checkpoints = ["{checkpoint}"]\nrobots = [0]\n')
    with pytest.raises(ConfigError, match=r"robots\[0\]"):
        load_study(bad)
    bad.write_text(f'checkpoints = ["{checkpoint}"]\n[parameter]\nprofile = "paper"\nmodel = "latency"\n')
    with pytest.raises(ConfigError, match="parameter.model"):
        load_study(bad)


def test_shipped_studies_are_valid():
    root = Path(__file__).resolve().parents[1]
    for path in sorted((root / "experiments").glob("*study*.toml")):
        study, _ = load_study(path)
        assert study.seeds >= 1, path


def test_the_certificate_is_a_study_dimension(tmp_path, checkpoint):
    study, text = load_study(write_study(tmp_path, checkpoint, "barrier_certificates = [true, false]\n"))
    result = run_study(study, text, tmp_path / "out", out=open(os.devnull, "w"))
    assert result["cells"] == 2 * 2 * 2 * 2
    rows = {(r["profile"], r["robots"], r["barrier_certificate"]): r for r in result["summary"]}
    assert len(rows) == 2 * 2 * 2
    assert all(r["barrier_interventions"] is not None for k, r in rows.items() if k[2])
    assert all(r["barrier_interventions"] is None or math.isnan(r["barrier_interventions"])
               for k, r in rows.items() if not k[2])
    assert "| off |" in (tmp_path / "out" / "summary.md").read_text()


def test_success_intervals_are_wilson_intervals_inside_zero_and_one():
    from agents.sweep import t_interval, wilson_interval

    p, low, high = wilson_interval(10, 10)
    assert p == 1.0 and high == pytest.approx(1.0) and low == pytest.approx(0.7225, abs=1e-4)  # 10 / 10: [0.72, 1]
    p, low, high = wilson_interval(1, 8)
    assert 0.0 <= low < p < high <= 1.0 and low == pytest.approx(0.0224, abs=1e-4)
    mean, low, high = t_interval([0.0, 1.0])  # two seeds: t(0.975, 1) = 12.706
    assert mean == 0.5 and high - mean == pytest.approx(12.706 * math.sqrt(0.5) / math.sqrt(2), abs=1e-3)
    mean, low, high = t_interval([2.0, 4.0, 6.0, 8.0] * 12)  # 47 degrees of freedom, a quantile no table held
    assert mean == 5.0 and high - mean == pytest.approx(2.0117 * math.sqrt(240 / 47) / math.sqrt(48), rel=1e-4)


def test_count_intervals_stay_inside_the_runs_where_a_t_interval_reaches_below_zero():
    """Too-close pair-ticks of ten runs, eight of them 0: the t interval's low end is negative, the bootstrap's is not."""
    from agents.sweep import bootstrap_interval, t_interval

    runs = [0.0] * 8 + [1500.0, 2450.0]
    assert t_interval(runs)[1] < 0.0
    mean, low, high = bootstrap_interval(runs)
    assert mean == pytest.approx(395.0) and 0.0 <= low < mean < high <= max(runs)
    assert bootstrap_interval(runs) == (mean, low, high), "a summary is reproducible"
    assert bootstrap_interval([7.0, 7.0, 7.0]) == (7.0, 7.0, 7.0)


def test_the_summary_shows_the_median_and_worst_run_of_the_too_close_pair_ticks():
    """Seven runs of none and three knots: the mean says 355, the median run 0 and the worst 1500."""
    from agents.sweep import median_and_worst, median_and_worst_text

    median, worst = median_and_worst([0.0] * 7 + [15.0, 1500.0, 1035.0, None])
    assert (median, worst) == (0.0, 1500.0)
    assert median_and_worst_text({"collisions_median": median, "collisions_worst": worst}, "collisions", 0) == "0 / 1500"
    assert median_and_worst_text({"collisions_median": float("nan"), "collisions_worst": float("nan")}, "collisions", 0) == "-"



def study_with(tmp_path: Path, checkpoint: Path, name: str, old: str = "", new: str = ""):
    """The tiny study in its own folder, with one setting changed."""
    (tmp_path / name).mkdir()
    path = write_study(tmp_path / name, checkpoint)
    path.write_text(path.read_text().replace(old, new))
    return load_study(path)


def test_a_study_copies_another_studys_identical_cells_instead_of_running_them(tmp_path, checkpoint):
    """--reuse-cells: the same cell, the same weights and the same world are the same run, so the copy is the run's
    record, and the provenance says where it came from."""
    source, _ = study_with(tmp_path, checkpoint, "a")
    run_study(source, None, tmp_path / "source", out=open(os.devnull, "w"))
    wider, text = study_with(tmp_path, checkpoint, "b", "seeds = 2", "seeds = 3")
    log = tmp_path / "log.txt"
    with log.open("w") as out:
        run_study(wider, text, tmp_path / "wider", out=out, reuse_from=(tmp_path / "source",))
    assert "0 already done, 4 to run (fast mode); 8 copied from the identical cells of other studies" in log.read_text()
    name = f"{checkpoint.name}_n2_paper_s1.json"
    assert (tmp_path / "wider" / "cells" / name).read_text() == (tmp_path / "source" / "cells" / name).read_text()
    provenance = json.loads((tmp_path / "wider" / "provenance.json").read_text())
    assert provenance["cells_run"] == 4 and [s["cells"] for s in provenance["cells_reused"]] == [8]


def test_cells_of_another_world_or_of_unrecorded_weights_are_not_reused(tmp_path, checkpoint):
    source, _ = study_with(tmp_path, checkpoint, "a")
    run_study(source, None, tmp_path / "source", out=open(os.devnull, "w"))
    longer, _ = study_with(tmp_path, checkpoint, "b", "ticks = 30", "ticks = 31")
    from agents.sweep import cells_of, reusable_cells, weights_sha256s
    assert reusable_cells(longer, cells_of(longer, tmp_path), [tmp_path / "source"], weights_sha256s(longer)) == {}
    for path in (tmp_path / "source" / "cells").glob("*.json"):  # as cells recorded before the weights' SHA-256
        entry = json.loads(path.read_text())
        del entry["weights_sha256"]
        path.write_text(json.dumps(entry))
    assert reusable_cells(source, cells_of(source, tmp_path), [tmp_path / "source"], weights_sha256s(source)) == {}


def test_no_two_lines_of_a_plot_look_alike_however_many_controllers_profiles_and_certificates():
    from agents.sweep import _series_styles

    series = {f"{c}-{p}-{b}": [{"checkpoint": c, "profile": p, "barrier_certificate": b, "robots": 4}]
              for c in ("checkpoints/a", "checkpoints/b", "checkpoints/c") for p in ("perfect", "paper", "silent")
              for b in (True, False)}
    styles = _series_styles(series, lambda row: row["profile"])
    assert len({tuple(sorted(style.items())) for style in styles.values()}) == len(series) == 18

"""``phmarl reproduce converge-table`` end to end on a tiny budget, and the rules of its table (agents/converge_table.py)."""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
from pathlib import Path

import pytest

from agents.converge_table import (PAPER_TABLE, SEPARATIONS_J_PER_M2_M, TABLE_KINDS, TABLE_SCENARIOS, TRAINING_RECORD,
                                   ConvergeStudy, Training, load_study, recipe, shipped_checkpoint, trainings_text)
from configuration import ConfigError, from_mapping

pytestmark = pytest.mark.integration  # twelve trainings end to end: make test-all

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "experiments" / "converge_table_tiny.toml"


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    out = tmp_path_factory.mktemp("converge")
    done = subprocess.run([sys.executable, "-m", "agents.cli", "reproduce", "converge-table", str(TINY), "--out", str(out)],
                          capture_output=True, text=True, cwd=ROOT, timeout=1500)
    return out, done


def test_the_command_trains_every_cell_and_writes_the_table_and_the_figure(tiny_run):
    out, done = tiny_run
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads((out / "table.json").read_text())
    assert sorted(report["trainings"]) == sorted(f"{s}_{k}_seed0" for s in TABLE_SCENARIOS for k in TABLE_KINDS)
    assert all(t["steps"] == 150 for t in report["trainings"].values())
    assert (out / "scalability.png").stat().st_size > 10_000
    table = (out / "table.md").read_text()
    for kind in TABLE_KINDS:
        assert f"| {kind} |" in table
    assert "paper 213 +/- 21" in table and "| PD to own goal |" in table and "| PD + separation |" in table


def test_each_classical_baseline_takes_the_gains_best_on_the_tuning_episodes(tiny_run):
    out, _ = tiny_run
    pd, separation = json.loads((out / "table.json").read_text())["baselines"]["navigation"]
    for baseline in (pd, separation):
        scores = baseline["tuning_rbar"]
        assert Path(baseline["checkpoint"]).name == max(scores, key=scores.get)
    assert len(separation["tuning_rbar"]) == len(SEPARATIONS_J_PER_M2_M)
    assert separation["goal_stiffness_n_per_m"] == pd["goal_stiffness_n_per_m"] and separation["separation_gain"] > 0


def test_the_fixed_team_ablations_are_evaluated_at_their_training_size_only(tiny_run):
    out, _ = tiny_run
    evaluations = json.loads((out / "table.json").read_text())["evaluations"]
    assert sorted(evaluations["sampling_mlp_seed0"]) == ["4"] and sorted(evaluations["sampling_msa_seed0"]) == ["4"]
    assert sorted(evaluations["sampling_phmarl_seed0"]) == ["2", "4"] and sorted(evaluations["sampling_gsa_seed0"]) == ["2", "4"]


def test_the_table_pools_the_episodes_it_reports(tiny_run):
    out, _ = tiny_run
    report = json.loads((out / "table.json").read_text())
    result = report["evaluations"]["navigation_phmarl_seed0"]["4"]
    episodes = result["rbar_episodes"]
    assert len(episodes) == 2
    assert abs(statistics.fmean(episodes) - result["rbar_mean"]) < 1e-3
    assert f"**{statistics.fmean(episodes):.0f} +/- {statistics.pstdev(episodes):.0f}**" in (out / "table.md").read_text()


def test_a_second_run_reuses_every_finished_training(tiny_run, tmp_path):
    out, _ = tiny_run
    again = subprocess.run([sys.executable, "-m", "agents.cli", "reproduce", "converge-table", str(TINY), "--out", str(out),
                            "--json"], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert again.returncode == 0, again.stderr[-2000:]
    assert "0 to run" in again.stderr


def test_a_shipped_checkpoint_counts_only_when_its_recipe_matches(tiny_run, tmp_path):
    out, _ = tiny_run
    shipped = tmp_path / "shipped"
    trained = Path(json.loads((out / "table.json").read_text())["trainings"]["sampling_gsa_seed0"]["checkpoint"])
    (shipped / "sampling_gsa_seed0").mkdir(parents=True)
    for name in ("weights.npz", "checkpoint.json"):
        (shipped / "sampling_gsa_seed0" / name).write_bytes((trained / name).read_bytes())
    study, _ = load_study(TINY)
    same = from_mapping(ConvergeStudy, {**_plain(study), "checkpoints": str(shipped)})
    other = from_mapping(ConvergeStudy, {**_plain(study), "checkpoints": str(shipped), "total_steps": 151})
    assert shipped_checkpoint(same, Training("sampling", "gsa", 0)) == shipped / "sampling_gsa_seed0"
    assert shipped_checkpoint(other, Training("sampling", "gsa", 0)) is None
    assert shipped_checkpoint(same, Training("sampling", "gsa", 1)) is None  # another seed


def test_a_shipped_checkpoint_recorded_before_a_field_existed_counts_as_trained_with_its_default(tiny_run, tmp_path):
    """A checkpoint shipped before an architecture field was added ran with that field's default: it still matches
    today's recipe (every shipped cell of the table predates some field)."""
    out, _ = tiny_run
    shipped = tmp_path / "shipped" / "sampling_gsa_seed0"
    trained = Path(json.loads((out / "table.json").read_text())["trainings"]["sampling_gsa_seed0"]["checkpoint"])
    shipped.mkdir(parents=True)
    (shipped / "weights.npz").write_bytes((trained / "weights.npz").read_bytes())
    record = json.loads((trained / "checkpoint.json").read_text())
    del record["config"]["train"]["architecture"]["kinetic_energy"], record["config"]["train"]["sac"]["critic"]
    (shipped / "checkpoint.json").write_text(json.dumps(record))
    study, _ = load_study(TINY)
    older = from_mapping(ConvergeStudy, {**_plain(study), "checkpoints": str(tmp_path / "shipped")})
    assert shipped_checkpoint(older, Training("sampling", "gsa", 0)) == shipped


def test_finished_trainings_ship_with_model_cards_and_are_then_taken_instead_of_trained(tiny_run, tmp_path):
    from agents.converge_table import ship_trainings
    from controllers.model_card import read_card

    out, _ = tiny_run
    study, _ = load_study(TINY)
    into = from_mapping(ConvergeStudy, {**_plain(study), "checkpoints": str(tmp_path / "converge")})
    written = ship_trainings(into, out)
    assert sorted(p.name for p in written) == sorted(f"{s}_{k}_seed0" for s in TABLE_SCENARIOS for k in TABLE_KINDS)
    card = read_card(tmp_path / "converge" / "sampling_gsa_seed0")
    assert card.recipe == (f"{study.recipes}/sampling_gsa.toml",) and "150 steps" in card.trained
    assert shipped_checkpoint(into, Training("sampling", "gsa", 0)) == tmp_path / "converge" / "sampling_gsa_seed0"
    assert ship_trainings(into, out) == []  # shipped once
    record = json.loads((tmp_path / "converge" / "sampling_gsa_seed0" / TRAINING_RECORD).read_text())
    assert record["steps"] == 150 and record["wall_minutes"] > 0 and "cores" in record["machine"], record


def test_the_table_says_how_long_every_training_ran_shipped_or_not():
    machine = "AMD EPYC; 2 logical cores"
    report = {"machine": machine, "trainings": {
        "a": {"shipped": True, "wall_minutes": 21.0, "stopped_because": "total_steps reached", "max_minutes": 30.0,
              "machine": machine},
        "b": {"wall_minutes": 30.1, "stopped_because": "max_minutes 30.0 reached", "max_minutes": 30.0,
              "machine": machine},  # stopped by its budget, then its last evaluation and checkpoint
        "c": {"shipped": True},  # shipped before its record was kept
        "d": {"wall_minutes": 31.0, "stopped_because": "total_steps reached", "max_minutes": 30.0, "machine": machine}}}
    text = trainings_text(report)
    assert "Trainings: 4, 2 run here and 2 shipped" in text, text
    assert "3 of them timed: 82.1 minutes in all, 21.0-31.0 each" in text, text
    assert "1 max_minutes 30.0 reached, 2 total_steps reached" in text, text
    assert "2 within their 30-minute budget (1 of them stopped by it, then evaluated and saved)" in text, text


def test_every_cell_has_a_recipe_with_one_budget_per_scenario():
    study = ConvergeStudy()
    for scenario in TABLE_SCENARIOS:
        budgets = {(c.sac.total_steps, c.sac.num_envs, c.sac.batch_size, c.run.max_minutes)
                   for c in (recipe(study, Training(scenario, kind, 0)) for kind in TABLE_KINDS)}
        assert len(budgets) == 1, (scenario, budgets)
        assert all((scenario, kind) in PAPER_TABLE for kind in TABLE_KINDS)


def test_a_study_naming_an_unknown_architecture_is_an_error_naming_the_key():
    with pytest.raises(ConfigError, match=r"kinds\[1\]: 'transformer' is not one of"):
        from_mapping(ConvergeStudy, {"kinds": ["phmarl", "transformer"]})


def _plain(study: ConvergeStudy) -> dict:
    from configuration import to_mapping

    return to_mapping(study)

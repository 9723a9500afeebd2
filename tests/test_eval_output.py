"""Where ``phmarl eval`` writes when not told: a folder per checkpoint and per kind of evaluation."""

from __future__ import annotations

from pathlib import Path

from training.eval_report import default_eval_folder


def test_evaluations_of_two_runs_latest_weights_go_to_two_folders():
    first = default_eval_folder(Path("runs/train/crossing/checkpoints/latest"), None, False, False)
    second = default_eval_folder(Path("runs/train/crossing_gated/checkpoints/latest"), None, False, False)
    assert first != second and first.name == "crossing_latest"
    assert default_eval_folder(Path("checkpoints/pd"), None, False, False) == Path("runs/eval/pd")


def test_a_masked_or_flattened_evaluation_does_not_overwrite_the_plain_one():
    folders = {default_eval_folder(Path("checkpoints/pd"), scenario, masked, flat)
               for scenario in (None, "robotarium_navigation_team") for masked in (False, True) for flat in (False, True)}
    assert len(folders) == 8


def test_a_policy_kept_at_an_evaluation_is_named_after_its_run_and_step():
    folder = default_eval_folder(Path("runs/train/crossing/checkpoints/step_0003000"), None, False, False)
    assert folder.name == "crossing_step_0003000"

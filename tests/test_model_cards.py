"""The catalogue: every shipped checkpoint has a model card naming recipes that exist, every recipe at the top of
experiments/train/ builds a shipped checkpoint or a paper table, and ``phmarl checkpoints`` lists them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from agents.cli import main
from agents.experiment import DEFAULT_CHECKPOINT
from configuration import ConfigError
from controllers.model_card import catalogue, read_card, shipped_checkpoints

ROOT = Path(__file__).resolve().parents[1]
CHECKPOINTS = ROOT / "checkpoints"
NOT_A_CHECKPOINT = {"appendix_b.toml": "the paper's Appendix B values, as they are", "navigation.toml": "a first VMAS training (docs/training.md)"}
"""Top-level recipes that build no shipped checkpoint (the paper table's are in experiments/train/converge/)."""


@pytest.mark.parametrize("folder", [str(path.relative_to(CHECKPOINTS)) for path in shipped_checkpoints(CHECKPOINTS)])
def test_every_shipped_checkpoint_has_a_card_whose_recipes_exist(folder):
    card = read_card(CHECKPOINTS / folder)
    missing = [recipe for recipe in card.recipe if not (ROOT / recipe).is_file()]
    assert not missing, f"{folder}'s card names recipes that are not there: {missing}"
    assert card.purpose and card.trained and card.deployment and card.evaluation


def test_exactly_one_checkpoint_is_the_default_and_it_is_the_cosims():
    defaults = [row["name"] for row in catalogue(CHECKPOINTS) if row["role"] == "default"]
    assert defaults == [Path(DEFAULT_CHECKPOINT).name] == ["robotarium_learned_heard_pairs"]


def test_every_top_level_recipe_builds_a_shipped_checkpoint_or_is_named_as_not_one():
    named = {recipe for row in catalogue(CHECKPOINTS) for recipe in row["recipe"]}
    unclaimed = [path.name for path in sorted((ROOT / "experiments" / "train").glob("*.toml"))
                 if f"experiments/train/{path.name}" not in named and path.name not in NOT_A_CHECKPOINT]
    assert not unclaimed, f"recipes at the top of experiments/train/ that no card names (move them to attempts/): {unclaimed}"


def test_every_attempt_opens_with_what_it_showed():
    attempts = sorted((ROOT / "experiments" / "train" / "attempts").glob("*.toml"))
    assert attempts
    unlabelled = [path.name for path in attempts if not path.read_text().startswith("# Showed: ")]
    assert not unlabelled, unlabelled


def test_a_card_without_a_purpose_is_refused_naming_the_key(tmp_path):
    (tmp_path / "card.toml").write_text('role = "default"\nrecipe = []\ntrained = "x"\ndeployment = "x"\nevaluation = "x"\n')
    with pytest.raises(ConfigError, match="purpose: missing key"):
        read_card(tmp_path)


def test_a_card_with_an_unknown_role_is_refused_naming_the_allowed_ones(tmp_path):
    (tmp_path / "card.toml").write_text('role = "best"\npurpose = "x"\nrecipe = []\ntrained = "x"\ndeployment = "x"\n'
                                        'evaluation = "x"\n')
    with pytest.raises(ConfigError, match="role.*baseline"):
        read_card(tmp_path)


def test_phmarl_checkpoints_lists_every_folder_with_its_success_rates(capsys):
    assert main(["checkpoints", "--json"]) == 0
    rows = {row["name"]: row for row in json.loads(capsys.readouterr().out)}
    assert set(rows) == {str(path.relative_to(CHECKPOINTS)) for path in shipped_checkpoints(CHECKPOINTS)}
    report = json.loads((CHECKPOINTS / "robotarium_separation" / "eval.json").read_text())
    assert rows["robotarium_separation"]["success"] == {str(r["robots"]): r["success_rate"] for r in report["results"]}

"""A shipped checkpoint's model card (``card.toml`` in its folder): what it is for, how it was made, how it did.

    role = "default"                       # default | comparison | baseline
    purpose = "what a user takes it for"
    recipe = ["experiments/train/a.toml"]  # the training stages in order; empty for a hand-set law
    trained = "steps, wall time, threads, machine, date"
    deployment = "the transform from the training checkpoint to this folder (phmarl transfer ...)"
    evaluation = "where its figures come from and the headline ones"

``phmarl checkpoints`` lists the cards with the success rates of the folder's ``eval.json`` where it has one.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from configuration import ConfigError, choices, from_mapping, to_mapping
from configuration.toml_files import read_toml

CARD_FILE = "card.toml"
ROLES = ("default", "comparison", "baseline")


@dataclass(frozen=True)
class ModelCard:
    role: str = field(metadata=choices(*ROLES))
    purpose: str
    recipe: tuple[str, ...]
    """Training recipes, stage by stage, relative to the project's root; () for a hand-set law."""
    trained: str
    deployment: str
    evaluation: str


def read_card(folder: str | Path) -> ModelCard:
    """The card of a checkpoint folder; a missing file or a bad key is a :class:`ConfigError` naming it."""
    path = Path(folder) / CARD_FILE
    if not path.is_file():
        raise ConfigError(f"{folder}: no {CARD_FILE} (every shipped checkpoint has a model card)")
    data = read_toml(path)
    missing = [name for name in ModelCard.__dataclass_fields__ if name not in data]
    if missing:
        raise ConfigError(f"{path}: {missing[0]}: missing key (a card has {', '.join(ModelCard.__dataclass_fields__)})")
    try:
        return from_mapping(ModelCard, data)
    except ConfigError as error:
        raise ConfigError(f"{path}: {error}") from None


def success_by_team_size(folder: str | Path) -> dict[int, float]:
    """Team size -> success rate, from the folder's ``eval.json`` (``phmarl eval --out``); {} without one."""
    path = Path(folder) / "eval.json"
    if not path.is_file():
        return {}
    results = json.loads(path.read_text()).get("results", [])
    return {int(row["robots"]): float(row["success_rate"]) for row in results if "success_rate" in row}


def shipped_checkpoints(root: str | Path) -> list[Path]:
    """Every checkpoint folder (one holding ``checkpoint.json``) under ``root``, nested ones included, by name."""
    return sorted(path.parent for path in Path(root).rglob("checkpoint.json"))


def catalogue(root: str | Path) -> list[dict]:
    """One row per checkpoint under ``root``: its name (relative to ``root``), card and success by team size."""
    rows = []
    for folder in shipped_checkpoints(root):
        rows.append({"name": str(folder.relative_to(root)), **to_mapping(read_card(folder)),
                     "success": success_by_team_size(folder)})
    return rows

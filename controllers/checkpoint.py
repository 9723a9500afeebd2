"""Checkpoints: a folder with the actor's weights as ``.npz`` and a ``checkpoint.json`` that says what they are.

    CHECKPOINT/weights.npz       every actor tensor by its module path ("mean.trunk_R.A.0", ...) and a
                                 ``__meta__`` JSON entry (format version, architecture, trunk activations):
                                 enough for :mod:`controllers.numpy_runtime` on its own
    CHECKPOINT/checkpoint.json   format version, architecture, the config that trained it, its
                                 evaluation, and the SHA-256 of weights.npz

Loading refuses a folder whose parts disagree (another weights file, another architecture, missing
or extra tensors, wrong shapes) with a :class:`CheckpointError` that says what differed.
"""

from __future__ import annotations

import hashlib
import io
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from controllers.actor import SquashedGaussianActor
from controllers.architecture import PolicyArchitecture
from controllers.attention import AttentionTrunk
from configuration import ConfigError, from_mapping, to_mapping
from controllers.numpy_runtime import FORMAT_VERSION, META_KEY

WEIGHTS_FILE = "weights.npz"
CHECKPOINT_FILE = "checkpoint.json"


class CheckpointError(ValueError):
    """A checkpoint folder is incomplete, inconsistent, or for another architecture."""


@dataclass
class Checkpoint:
    actor: SquashedGaussianActor
    architecture: PolicyArchitecture
    config: dict[str, Any] = field(default_factory=dict)
    evaluation: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None

    @property
    def weights_path(self) -> Path:
        if self.path is None:
            raise CheckpointError("this checkpoint was not loaded from a folder")
        return self.path / WEIGHTS_FILE


def weights_meta(actor: SquashedGaussianActor) -> dict[str, Any]:
    """The ``__meta__`` entry of weights.npz: what a reader needs to run the arrays."""
    activations = {name: module.out_activation for name, module in actor.named_modules() if isinstance(module, AttentionTrunk)}
    return {"format_version": FORMAT_VERSION, "architecture": to_mapping(actor.architecture), "trunk_activations": activations}


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def save_checkpoint(directory: str | Path, actor: SquashedGaussianActor, config: Mapping[str, Any] | None = None,
                    evaluation: Mapping[str, Any] | None = None) -> Path:
    """Write ``directory/weights.npz`` and ``directory/checkpoint.json``; returns the folder."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    meta = weights_meta(actor)
    arrays = {name: tensor.detach().cpu().numpy() for name, tensor in actor.state_dict().items()}
    buffer = io.BytesIO()
    np.savez(buffer, **arrays, **{META_KEY: np.array(json.dumps(meta, sort_keys=True))})
    (directory / WEIGHTS_FILE).write_bytes(buffer.getvalue())
    record = {
        "format_version": FORMAT_VERSION,
        "architecture": meta["architecture"],
        "config": dict(config or {}),
        "evaluation": dict(evaluation or {}),
        "weights_sha256": _sha256(directory / WEIGHTS_FILE),
    }
    (directory / CHECKPOINT_FILE).write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")
    return directory


def load_checkpoint(directory: str | Path, dtype: torch.dtype = torch.float32) -> Checkpoint:
    """Read a checkpoint folder into a torch actor, checking every part against the others."""
    directory = Path(directory)
    record_path, weights_path = directory / CHECKPOINT_FILE, directory / WEIGHTS_FILE
    for required in (record_path, weights_path):
        if not required.is_file():
            raise CheckpointError(f"{directory}: missing {required.name}")
    try:
        record = json.loads(record_path.read_text())
    except json.JSONDecodeError as error:
        raise CheckpointError(f"{record_path}: not valid JSON: {error}") from error
    if record.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(f"{record_path}: format_version {record.get('format_version')!r}, this code reads {FORMAT_VERSION}")
    if record.get("weights_sha256") != _sha256(weights_path):
        raise CheckpointError(f"{weights_path}: its SHA-256 differs from weights_sha256 in {CHECKPOINT_FILE}: the files are not a pair")
    try:
        architecture = from_mapping(PolicyArchitecture, record.get("architecture", {}), prefix="architecture.")
    except ConfigError as error:
        raise CheckpointError(f"{record_path}: {error}") from error
    with np.load(weights_path, allow_pickle=False) as data:
        arrays = {key: data[key] for key in data.files}
    meta = json.loads(str(arrays.pop(META_KEY, "{}")))
    if meta.get("architecture") != record["architecture"]:
        raise CheckpointError(f"{weights_path}: its {META_KEY} architecture differs from the one in {CHECKPOINT_FILE}")
    actor = SquashedGaussianActor(architecture).to(dtype)
    expected = actor.state_dict()
    missing, unexpected = sorted(set(expected) - set(arrays)), sorted(set(arrays) - set(expected))
    if missing or unexpected:
        raise CheckpointError(f"{weights_path}: tensors missing {missing}, unexpected {unexpected} for kind {architecture.kind!r}")
    for name, tensor in expected.items():
        if tuple(arrays[name].shape) != tuple(tensor.shape):
            raise CheckpointError(f"{weights_path}: {name} has shape {arrays[name].shape}, architecture needs {tuple(tensor.shape)}")
    actor.load_state_dict({name: torch.from_numpy(array).to(dtype) for name, array in arrays.items()})
    return Checkpoint(actor=actor, architecture=architecture, config=record.get("config", {}),
                      evaluation=record.get("evaluation", {}), path=directory)

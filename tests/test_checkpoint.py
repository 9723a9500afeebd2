"""Checkpoints round-trip and refuse mismatched parts with an error that says what differed."""

import json

import numpy as np
import pytest
import torch

from controllers.checkpoint import CHECKPOINT_FILE, WEIGHTS_FILE, CheckpointError, load_checkpoint, save_checkpoint
from controllers.numpy_runtime import PolicyRuntime, RuntimeWeightsError
from tests.conftest import random_actor, random_graph, random_states


def test_saved_checkpoint_loads_to_the_same_actions(actor, tmp_path):
    save_checkpoint(tmp_path, actor, config={"seed": 3}, evaluation={"rbar_mean": -1.0})
    loaded = load_checkpoint(tmp_path, dtype=torch.float64)
    states, adjacency = random_states(5, seed=1), random_graph(5, seed=1)
    assert torch.equal(loaded.actor(states, adjacency, deterministic=True).action, actor(states, adjacency, deterministic=True).action)
    assert loaded.config == {"seed": 3} and loaded.evaluation == {"rbar_mean": -1.0}
    assert loaded.architecture == actor.architecture


def test_weights_from_another_checkpoint_are_refused(actor, tmp_path):
    save_checkpoint(tmp_path / "a", actor)
    save_checkpoint(tmp_path / "b", random_actor(seed=7))
    (tmp_path / "a" / WEIGHTS_FILE).write_bytes((tmp_path / "b" / WEIGHTS_FILE).read_bytes())
    with pytest.raises(CheckpointError, match="SHA-256"):
        load_checkpoint(tmp_path / "a")


def rewrite_weights(directory, edit):
    """Apply ``edit`` to the arrays of weights.npz and re-sign the pair, as a careless tool would."""
    import hashlib

    with np.load(directory / WEIGHTS_FILE) as data:
        arrays = {key: data[key] for key in data.files}
    edit(arrays)
    np.savez(directory / WEIGHTS_FILE, **arrays)
    record = json.loads((directory / CHECKPOINT_FILE).read_text())
    record["weights_sha256"] = hashlib.sha256((directory / WEIGHTS_FILE).read_bytes()).hexdigest()
    (directory / CHECKPOINT_FILE).write_text(json.dumps(record))


def test_missing_tensor_is_named(actor, tmp_path):
    save_checkpoint(tmp_path, actor)
    rewrite_weights(tmp_path, lambda arrays: arrays.pop("mean.trunk_J.D.2"))
    with pytest.raises(CheckpointError, match="mean.trunk_J.D.2"):
        load_checkpoint(tmp_path)


def test_wrong_shape_is_named(actor, tmp_path):
    save_checkpoint(tmp_path, actor)
    rewrite_weights(tmp_path, lambda arrays: arrays.update({"mean.trunk_R.A.0": np.zeros((3, 6))}))
    with pytest.raises(CheckpointError, match=r"mean.trunk_R.A.0 has shape \(3, 6\)"):
        load_checkpoint(tmp_path)


def edit_architecture(directory, key, value):
    record = json.loads((directory / CHECKPOINT_FILE).read_text())
    record["architecture"][key] = value
    (directory / CHECKPOINT_FILE).write_text(json.dumps(record))


def test_architecture_disagreeing_with_the_weights_is_refused(actor, tmp_path):
    save_checkpoint(tmp_path, actor)
    edit_architecture(tmp_path, "n_extra", 2)
    with pytest.raises(CheckpointError, match="architecture differs"):
        load_checkpoint(tmp_path)


def test_out_of_range_architecture_value_is_named(actor, tmp_path):
    save_checkpoint(tmp_path, actor)
    edit_architecture(tmp_path, "drag_per_step", 1.5)
    with pytest.raises(CheckpointError, match=r"architecture.drag_per_step: 1.5 is outside the allowed range \[0.0, 1.0\]"):
        load_checkpoint(tmp_path)


def test_checkpoint_of_every_architecture_round_trips(float64, tmp_path):
    for kind, extra in (("mlp", {"n_robots": 3}), ("msa", {"n_robots": 3}), ("gsa", {})):
        actor = random_actor(kind, **extra)
        save_checkpoint(tmp_path / kind, actor)
        loaded = load_checkpoint(tmp_path / kind, dtype=torch.float64)
        states, adjacency = random_states(3), random_graph(3)
        assert torch.equal(loaded.actor(states, adjacency, deterministic=True).action,
                           actor(states, adjacency, deterministic=True).action), kind


def test_numpy_runtime_refuses_an_ablation(float64, tmp_path):
    save_checkpoint(tmp_path, random_actor("gsa"))
    with pytest.raises(RuntimeWeightsError, match="runs kinds 'phmarl', 'classical', the file holds 'gsa'"):
        PolicyRuntime.load(tmp_path / WEIGHTS_FILE)


def test_numpy_runtime_refuses_a_file_without_metadata(tmp_path):
    np.savez(tmp_path / "plain.npz", a=np.zeros(3))
    with pytest.raises(RuntimeWeightsError, match="__meta__"):
        PolicyRuntime.load(tmp_path / "plain.npz")


def test_numpy_runtime_names_a_misshapen_layer(actor, tmp_path):
    save_checkpoint(tmp_path, actor)
    rewrite_weights(tmp_path, lambda arrays: arrays.update({"mean.trunk_H.C.1": np.zeros((8, 3))}))
    with pytest.raises(RuntimeWeightsError, match=r"mean.trunk_H.C.1: shape \(8, 3\)"):
        PolicyRuntime.load(tmp_path / WEIGHTS_FILE)

"""The classical baselines (controllers/classical_policy.py): a PD law, with and without separation, hand-set in the
IDA-PBC structure, one answer in torch and in the numpy rounds, and a checkpoint that everything runs."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from agents.cli import main
from controllers.actor import SquashedGaussianActor
from controllers.architecture import PolicyArchitecture
from controllers.checkpoint import load_checkpoint
from controllers.classical_checkpoint import write_classical_checkpoint
from controllers.neighbourhood import adjacency_from_positions
from controllers.numpy_runtime import PolicyRuntime
from controllers.robot_runtime import load_checkpoint_policy
from controllers.three_rounds import team_rounds
from tests.conftest import random_states, to_numpy

DRAG_FORCE_PER_MOMENTUM = 0.25 / 0.1  # b / m of the VMAS model (drag 0.25 per 0.1 s step, 1 kg)


def classical(**gains) -> SquashedGaussianActor:
    return SquashedGaussianActor(PolicyArchitecture(kind="classical", interconnection="own", **gains)).to(torch.float64)


def test_pd_is_the_critically_damped_law_with_the_drag_cancelled(float64):
    states = random_states(5, seed=1)
    adjacency = adjacency_from_positions(states[..., :2], 0.75)
    mean = classical(goal_stiffness_n_per_m=9.0)(states, adjacency, deterministic=True).policy.mean
    q, p, g = states[..., :2], states[..., 2:4], states[..., 4:6]
    torch.testing.assert_close(mean, -9.0 * (q - g) - 6.0 * p + DRAG_FORCE_PER_MOMENTUM * p, rtol=0, atol=1e-12)


def test_the_separation_pushes_only_robots_within_its_distance(float64):
    states = torch.zeros(1, 3, 6, dtype=torch.float64)
    states[0, :, 0] = torch.tensor([0.0, 0.2, 1.0])  # robots 0 and 1 at 0.2 m, robot 2 far; all on their goals, at rest
    states[..., 4:6] = states[..., 0:2]
    adjacency = torch.ones(1, 3, 3, dtype=torch.bool)
    mean = classical(separation_gain=100.0, separation_distance_m=0.3)(states, adjacency, deterministic=True).policy.mean
    push = 2.0 * 100.0 * (0.3 - 0.2)
    torch.testing.assert_close(mean[0], torch.tensor([[-push, 0.0], [push, 0.0], [0.0, 0.0]], dtype=torch.float64))


@pytest.mark.parametrize("graph", ["disk", "thinned"])
@pytest.mark.parametrize("separation_gain", [0.0, 100.0])
def test_the_numpy_rounds_run_the_classical_law_as_torch_does(tmp_path, graph, separation_gain):
    folder = write_classical_checkpoint(tmp_path / "pd", separation_gain=separation_gain, interaction_graph=graph)
    actor = load_checkpoint(folder, dtype=torch.float64).actor
    runtime = PolicyRuntime.load(folder / "weights.npz")
    states = random_states(9, seed=4, half_width_m=0.5)
    adjacency = adjacency_from_positions(states[..., :2], 0.75)
    batched = actor(states, adjacency, deterministic=True).policy
    rounds = team_rounds(runtime, to_numpy(states[0]), to_numpy(adjacency[0]), r_comm_m=0.75)
    np.testing.assert_allclose(rounds.mean, to_numpy(batched.mean[0]), rtol=0, atol=1e-10)
    silent = team_rounds(runtime, to_numpy(states[0]), to_numpy(adjacency[0]), r_comm_m=0.75, deliver=lambda *m: None)
    assert np.allclose(silent.mean, rounds.mean, atol=1e-9) == (separation_gain == 0.0)  # only separation needs messages


def test_the_classical_command_writes_a_checkpoint_with_its_gains(tmp_path, capsys):
    code = main(["classical", "--separation-gain", "100", "--goal-stiffness", "4", "--out", str(tmp_path / "pd_sep"),
                 "--json"])
    assert code == 0 and json.loads(capsys.readouterr().out)["checkpoint"] == str(tmp_path / "pd_sep")
    loaded = load_checkpoint(tmp_path / "pd_sep")
    assert loaded.architecture.kind == "classical" and loaded.architecture.time_scale == 2.64
    assert loaded.config["derived_from"]["hand_set"] == {"goal_stiffness_n_per_m": 4.0, "goal_damping_n_s_per_m": 4.0,
                                                         "separation_gain": 100.0, "separation_distance_m": 0.3}
    assert loaded.config["deployment"]["r_comm_m"] == 0.75
    assert load_checkpoint_policy(tmp_path / "pd_sep").kind == "classical"


def test_a_classical_gain_out_of_range_names_the_key(tmp_path):
    with pytest.raises(ValueError, match="goal_stiffness_n_per_m"):
        write_classical_checkpoint(tmp_path / "bad", goal_stiffness_n_per_m=1e6)


def test_a_classical_controller_may_not_hold_a_learned_term():
    from configuration import ConfigError
    with pytest.raises(ConfigError, match="pair_energy"):
        PolicyArchitecture(kind="classical", pair_energy=(4,)).validate()


def test_masking_the_neighbours_takes_the_separation_away_in_vmas(tmp_path):
    from training.evaluation import evaluate
    actor = load_checkpoint(write_classical_checkpoint(tmp_path / "pd_sep", separation_gain=100.0)).actor
    heard = evaluate(actor, "robotarium_navigation_native", 8, 4, seed=3, r_comm_m=0.75)
    masked = evaluate(actor, "robotarium_navigation_native", 8, 4, seed=3, r_comm_m=0.75, mask_neighbours=True)
    assert masked.collisions > 3 * max(heard.collisions, 1.0), (heard.collisions, masked.collisions)

"""A policy deployed on another scenario: its robot model, a length scale and a radius (controllers/transfer.py)."""

from __future__ import annotations

import csv
import json

import pytest
import torch

from agents.cli import main
from configuration import from_mapping
from controllers.checkpoint import load_checkpoint, save_checkpoint
from training.eval_report import checkpoint_scenario
from controllers.numpy_runtime import PolicyRuntime
from training.loop import Trainer
from training.training_config import TrainConfig
from controllers.transfer import scenario_dynamics, transferred_actor, write_transferred_checkpoint
from tests.conftest import random_actor, random_graph, random_states
from tests.test_training_run import TINY


def test_a_transferred_actor_has_the_deployment_robots_and_the_same_weights():
    source = random_actor()
    moved = transferred_actor(source, "robotarium_navigation", 1.6)
    robotarium = scenario_dynamics("robotarium_navigation")
    assert moved.architecture.dt_s == robotarium["dt_s"] and moved.architecture.action_scale == robotarium["action_scale"]
    assert moved.architecture.length_scale == 1.6
    for name, tensor in source.state_dict().items():
        assert torch.equal(moved.state_dict()[name], tensor), name


def test_a_transferred_checkpoint_records_its_scenario_and_deployment_radius(tmp_path):
    save_checkpoint(tmp_path / "source", random_actor(), config={"train": {"scenario": {"name": "navigation"}}})
    write_transferred_checkpoint(tmp_path / "source", tmp_path / "moved", "robotarium_navigation", 1.6, r_comm_m=0.28)
    moved = load_checkpoint(tmp_path / "moved")
    assert checkpoint_scenario(moved.config, tmp_path / "moved") == "robotarium_navigation"
    assert moved.config["deployment"]["r_comm_m"] == 0.28
    assert moved.config["derived_from"]["length_scale"] == 1.6
    assert moved.config["derived_from"]["config"]["train"]["scenario"]["name"] == "navigation"
    states, adjacency = random_states(4).float(), random_graph(4, seed=3)
    assert torch.isfinite(moved.actor(states, adjacency, deterministic=True).action).all()


def test_a_transfer_that_changes_one_field_keeps_the_sources_scales_and_radius(tmp_path, capsys):
    save_checkpoint(tmp_path / "source", random_actor())
    write_transferred_checkpoint(tmp_path / "source", tmp_path / "deployed", "robotarium_navigation_native", 1.6,
                                 r_comm_m=0.28, time_scale=2.64)
    code = main(["transfer", str(tmp_path / "deployed"), "--scenario", "robotarium_navigation_native",
                 "--separation-gain", "50", "--out", str(tmp_path / "stiffer")])
    assert code == 0, capsys.readouterr().err
    stiffer = load_checkpoint(tmp_path / "stiffer")
    assert (stiffer.architecture.length_scale, stiffer.architecture.time_scale) == (1.6, 2.64)
    assert stiffer.architecture.separation_gain == 50.0 and stiffer.config["deployment"]["r_comm_m"] == 0.28


def test_transfer_to_a_scenario_with_other_context_is_refused(tmp_path, capsys):
    save_checkpoint(tmp_path / "source", random_actor())
    code = main(["transfer", str(tmp_path / "source"), "--scenario", "sampling", "--out", str(tmp_path / "moved")])
    assert code == 2 and "context features" in capsys.readouterr().err


def test_the_transfer_command_writes_a_checkpoint(tmp_path, capsys):
    save_checkpoint(tmp_path / "source", random_actor())
    code = main(["transfer", str(tmp_path / "source"), "--scenario", "robotarium_navigation", "--length-scale", "1.36",
                 "--out", str(tmp_path / "moved"), "--json"])
    assert code == 0 and json.loads(capsys.readouterr().out)["checkpoint"] == str(tmp_path / "moved")
    assert load_checkpoint(tmp_path / "moved").architecture.length_scale == 1.36


def test_the_transfer_command_puts_a_policy_on_the_thinned_graph_and_records_it(tmp_path, capsys):
    save_checkpoint(tmp_path / "source", random_actor())
    code = main(["transfer", str(tmp_path / "source"), "--scenario", "robotarium_navigation_native", "--time-scale", "2.64",
                 "--r-comm", "0.75", "--interaction-graph", "thinned", "--out", str(tmp_path / "moved")])
    assert code == 0
    moved = load_checkpoint(tmp_path / "moved")
    assert moved.architecture.interaction_graph == "thinned"
    assert moved.config["derived_from"]["interaction_graph"] == "thinned"
    source = load_checkpoint(tmp_path / "source").actor.state_dict()
    assert all(torch.equal(tensor, source[name]) for name, tensor in moved.actor.state_dict().items())


def test_transfer_refuses_the_thinned_graph_for_a_policy_that_sees_the_whole_team(tmp_path, capsys):
    save_checkpoint(tmp_path / "source", random_actor(kind="mlp", n_robots=4))
    code = main(["transfer", str(tmp_path / "source"), "--scenario", "robotarium_navigation", "--interaction-graph", "thinned",
                 "--out", str(tmp_path / "moved")])
    assert code == 2 and "interaction_graph: 'thinned' needs a kind that runs on the graph" in capsys.readouterr().err


@pytest.mark.integration
def test_training_with_a_transfer_table_evaluates_and_keeps_the_deployed_policy(tmp_path):
    data = json.loads(json.dumps(TINY))
    data["scenario"] = {"name": "navigation", "n_robots": 3, "episode_steps": 15}
    data["transfer"] = {"scenario": "robotarium_navigation", "length_scale": 1.6, "r_comm_m": 0.28}
    trainer = Trainer(from_mapping(TrainConfig, data), tmp_path, out=open("/dev/null", "w"))
    trainer.run()
    with (tmp_path / "transfer_eval_log.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert [int(r["step"]) for r in rows] == [20, 40]
    assert {r["scenario"] for r in rows} == {"robotarium_navigation"}
    best = load_checkpoint(tmp_path / "checkpoints" / "transfer_best")
    assert best.architecture.dt_s == scenario_dynamics("robotarium_navigation")["dt_s"]
    assert best.config["scenario"] == "robotarium_navigation" and best.config["deployment"]["r_comm_m"] == 0.28
    assert best.evaluation["scenario"] == "robotarium_navigation"
    assert load_checkpoint(tmp_path / "checkpoints" / "latest").architecture.length_scale == 1.0


@pytest.mark.parametrize("key,value", [("scenario", "nowhere"), ("length_scale", 0.0)])
def test_a_malformed_transfer_table_names_the_key(key, value):
    from configuration import ConfigError

    with pytest.raises(ConfigError, match=f"transfer.{key}"):
        from_mapping(TrainConfig, {"transfer": {key: value}})


def test_the_transfer_command_stiffens_a_separation_energy_and_records_it(tmp_path):
    save_checkpoint(tmp_path / "source", random_actor(interconnection="own", separation_gain=100.0, separation_distance_m=0.3))
    code = main(["transfer", str(tmp_path / "source"), "--scenario", "robotarium_navigation_native", "--time-scale", "2.64",
                 "--r-comm", "0.75", "--separation-gain", "1000", "--out", str(tmp_path / "moved")])
    assert code == 0
    moved = load_checkpoint(tmp_path / "moved")
    assert (moved.architecture.separation_gain, moved.architecture.separation_distance_m) == (1000.0, 0.3)
    assert moved.config["derived_from"]["separation_gain"] == 1000.0
    assert moved.config["derived_from"]["interconnection"] == "own"
    runtime = PolicyRuntime.load(tmp_path / "moved" / "weights.npz")
    assert runtime.separation_gain == 1000.0 and runtime.own_interconnection


def test_a_transfer_changes_only_how_the_weights_are_used(tmp_path):
    from controllers.transfer import transferred_architecture
    with pytest.raises(ValueError, match="potential: a transfer changes only interconnection"):
        transferred_architecture(random_actor().architecture, "robotarium_navigation_native", 1.0, changes={"potential": "plain"})


def test_the_transfer_command_makes_a_policy_observe_its_driven_point_and_a_later_transfer_keeps_it(tmp_path):
    save_checkpoint(tmp_path / "source", random_actor())
    assert main(["transfer", str(tmp_path / "source"), "--scenario", "robotarium_navigation_native", "--time-scale", "2.64",
                 "--observed-point", "0.05", "--out", str(tmp_path / "point")]) == 0
    assert main(["transfer", str(tmp_path / "point"), "--scenario", "robotarium_navigation_native",
                 "--separation-gain", "10", "--out", str(tmp_path / "again")]) == 0
    for folder in ("point", "again"):
        assert load_checkpoint(tmp_path / folder).config["derived_from"]["observed_point_m"] == 0.05
        assert PolicyRuntime.load(tmp_path / folder / "weights.npz").observed_point_m == 0.05
    assert PolicyRuntime.load(tmp_path / "source" / "weights.npz").observed_point_m == 0.0

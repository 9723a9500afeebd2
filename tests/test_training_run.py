"""Short real trainings: every architecture on every scenario, checkpoints, resuming, the CLI."""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from agents.cli import BROKEN_PIPE_EXIT, main
from controllers.checkpoint import load_checkpoint
from configuration import ConfigError, from_mapping, to_mapping
from training.loop import TRAINING_STATE_FILE, Trainer
from training.training_config import SCENARIO_NAMES, TrainConfig

ROOT = Path(__file__).resolve().parents[1]
TINY = {"sac": {"num_envs": 4, "total_steps": 40, "random_steps": 10, "batch_size": 32, "critic_hidden": [32]},
        "run": {"threads": 1, "compile": False, "eval_interval": 20, "eval_episodes": 2, "eval_episode_steps": 15, "checkpoint_interval": 10, "log_interval_s": 0.0}}


def tiny_config(scenario: str = "robotarium_navigation", kind: str = "phmarl", **sac) -> TrainConfig:
    data = json.loads(json.dumps(TINY))
    data["scenario"] = {"name": scenario, "n_robots": 3, "episode_steps": 15}
    data["architecture"] = {"kind": kind, **({"n_robots": 3} if kind in ("mlp", "msa") else {})}
    data["sac"].update(sac)
    return from_mapping(TrainConfig, data)


def finite_losses(run_dir) -> list[dict]:
    with (run_dir / "train_log.csv").open() as handle:
        rows = [r for r in csv.DictReader(handle) if r["critic_loss"]]
    assert rows, "no update was logged"
    assert all(math.isfinite(float(r[c])) for r in rows for c in ("critic_loss", "actor_loss", "alpha", "entropy"))
    return rows


@pytest.mark.parametrize("scenario", [s if s == "navigation" else pytest.param(s, marks=pytest.mark.integration)
                                      for s in SCENARIO_NAMES])
@pytest.mark.parametrize("kind", ["phmarl", "mlp", "msa", "gsa"])
def test_short_training_has_finite_losses_and_its_checkpoint_round_trips(tmp_path, scenario, kind):
    result = Trainer(tiny_config(scenario, kind), tmp_path, out=open("/dev/null", "w")).run()
    assert result.steps == 40 and result.updates == 30
    finite_losses(tmp_path)
    checkpoint = load_checkpoint(tmp_path / "checkpoints" / "latest")
    assert checkpoint.config["train"]["scenario"]["name"] == scenario
    states = torch.randn(2, 3, checkpoint.architecture.token_dim)
    adjacency = torch.ones(2, 3, 3, dtype=torch.bool)
    reloaded = checkpoint.actor(states, adjacency, deterministic=True).action
    assert torch.isfinite(reloaded).all()
    assert checkpoint.evaluation["robots"] == 3


def test_checkpoint_holds_the_trained_weights(tmp_path):
    trainer = Trainer(tiny_config(), tmp_path, out=open("/dev/null", "w"))
    trainer.run()
    checkpoint = load_checkpoint(tmp_path / "checkpoints" / "latest")
    for name, tensor in trainer.actor.state_dict().items():
        assert torch.equal(checkpoint.actor.state_dict()[name], tensor), name


def test_a_run_that_keeps_its_evaluated_policies_has_one_checkpoint_per_evaluation(tmp_path):
    data = to_mapping(tiny_config())
    data["run"]["keep_evaluated"] = True
    trainer = Trainer(from_mapping(TrainConfig, data), tmp_path, out=open("/dev/null", "w"))
    trainer.run()
    kept = sorted(p.name for p in (tmp_path / "checkpoints").glob("step_*"))
    assert kept == ["step_0000020", "step_0000040"]
    last = load_checkpoint(tmp_path / "checkpoints" / "step_0000040")
    for name, tensor in trainer.actor.state_dict().items():
        assert torch.equal(last.actor.state_dict()[name], tensor), name
    assert load_checkpoint(tmp_path / "checkpoints" / "step_0000020").config["step"] == 20


def test_interrupted_training_resumes_where_it_was_saved(tmp_path):
    config = tiny_config()
    first = Trainer(config, tmp_path, out=open("/dev/null", "w"))
    real_step = first.env.step

    def interrupt_after_25(actions):
        if first.step == 25:
            raise KeyboardInterrupt
        return real_step(actions)

    first.env.step = interrupt_after_25
    with pytest.raises(KeyboardInterrupt):
        first.run()
    second = Trainer(config, tmp_path, out=open("/dev/null", "w"))
    assert second.step == 25 and second.sac.updates == 15 and second.buffer.size == 25 * 4
    result = second.run()
    assert result.steps == 40 and result.updates == 30


def test_a_run_folder_refuses_another_configuration(tmp_path):
    Trainer(tiny_config(), tmp_path, out=open("/dev/null", "w"))
    with pytest.raises(ConfigError, match="another configuration"):
        Trainer(tiny_config(batch_size=16), tmp_path, out=open("/dev/null", "w"))


def test_dynamics_come_from_the_scenario(tmp_path):
    trainer = Trainer(tiny_config(), tmp_path, out=open("/dev/null", "w"))
    assert (trainer.architecture.dt_s, trainer.architecture.max_speed_m_s) == (pytest.approx(0.099), 0.15)
    assert trainer.architecture.drag_per_step == pytest.approx(0.2475)
    assert trainer.architecture.action_scale == pytest.approx(0.375)  # terminal speed 0.15 m/s


def test_conflicting_dynamics_name_the_key(tmp_path):
    data = json.loads(json.dumps(TINY))
    data["architecture"] = {"dt_s": 0.05}
    with pytest.raises(ConfigError, match="architecture.dt_s"):
        Trainer(from_mapping(TrainConfig, data), tmp_path, out=open("/dev/null", "w"))


@pytest.mark.integration
def test_train_and_eval_commands_write_the_run_and_the_json(tmp_path, capsys):
    config = tmp_path / "tiny.toml"
    config.write_text('[scenario]\nname = "navigation"\nn_robots = 3\nepisode_steps = 15\n'
                      '[sac]\nnum_envs = 4\ntotal_steps = 20\nrandom_steps = 10\nbatch_size = 32\ncritic_hidden = [32]\n'
                      '[run]\nthreads = 1\ncompile = false\neval_interval = 20\neval_episodes = 2\nlog_interval_s = 0.0\n')
    assert main(["train", str(config), "--run-dir", str(tmp_path / "run")]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["steps"] == 20
    for produced in ("config.toml", "config.json", "train_log.csv", "eval_log.csv", "training_curve.png"):
        assert (tmp_path / "run" / produced).is_file(), produced
    assert main(["eval", str(tmp_path / "run" / "checkpoints" / "best"), "--robots", "2,3", "--episodes", "2",
                 "--json", "--out", str(tmp_path / "eval")]) == 0
    report = json.loads(capsys.readouterr().out)
    assert [r["robots"] for r in report["results"]] == [2, 3]
    for key in ("episodes", "rbar_mean", "rbar_std", "success_rate", "collisions", "final_distance_mean_m"):
        assert key in report["results"][0]
    assert (tmp_path / "eval" / "eval.png").is_file()


def test_a_training_whose_output_pipe_closes_runs_to_its_end_and_saves(tmp_path):
    config = tmp_path / "tiny.toml"
    config.write_text('[scenario]\nname = "navigation"\nn_robots = 3\nepisode_steps = 15\n'
                      '[sac]\nnum_envs = 4\ntotal_steps = 60\nrandom_steps = 10\nbatch_size = 32\ncritic_hidden = [32]\n'
                      '[run]\nthreads = 1\ncompile = false\neval_interval = 30\neval_episodes = 2\n'
                      'eval_episode_steps = 15\ncheckpoint_interval = 10\nlog_interval_s = 0.0\n')
    run_dir = tmp_path / "run"
    read_end, write_end = os.pipe()
    os.close(read_end)  # nobody reads: every write of the training meets a closed pipe
    try:
        training = subprocess.Popen([sys.executable, "-m", "agents.cli", "train", str(config), "--run-dir", str(run_dir)],
                                    stdout=write_end, stderr=write_end, cwd=ROOT)
    finally:
        os.close(write_end)
    assert training.wait(timeout=300) == BROKEN_PIPE_EXIT  # its final summary could not be written
    assert torch.load(run_dir / TRAINING_STATE_FILE, weights_only=False)["step"] == 60
    assert load_checkpoint(run_dir / "checkpoints" / "latest").config["step"] == 60


def test_malformed_training_config_names_the_key(tmp_path, capsys):
    config = tmp_path / "bad.toml"
    config.write_text("[sac]\ngamma = 1.5\n")
    assert main(["train", str(config), "--run-dir", str(tmp_path / "run")]) == 2
    assert "sac.gamma" in capsys.readouterr().err


@pytest.mark.integration
def test_resuming_may_change_how_the_run_is_run_but_not_what_it_learns(tmp_path):
    Trainer(tiny_config(), tmp_path, out=open("/dev/null", "w")).run()
    data = json.loads(json.dumps(TINY))
    data["scenario"] = {"name": "robotarium_navigation", "n_robots": 3, "episode_steps": 15}
    data["run"].update(threads=2, eval_episodes=3)
    data["sac"]["total_steps"] = 50
    with pytest.raises(ConfigError, match="another configuration"):  # total_steps is part of [sac]
        Trainer(from_mapping(TrainConfig, data), tmp_path, out=open("/dev/null", "w"))
    data["sac"]["total_steps"] = 40
    resumed = Trainer(from_mapping(TrainConfig, data), tmp_path, out=open("/dev/null", "w"))
    assert resumed.step == 40


@pytest.mark.integration
def test_sigterm_stops_training_with_its_state_saved(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    config = tmp_path / "long.toml"
    config.write_text('[scenario]\nname = "navigation"\nn_robots = 3\nepisode_steps = 15\n'
                      '[sac]\nnum_envs = 4\ntotal_steps = 100000\nrandom_steps = 10\nbatch_size = 32\ncritic_hidden = [32]\n'
                      '[run]\nthreads = 1\ncompile = false\neval_interval = 100000\ncheckpoint_interval = 100000\nlog_interval_s = 0.0\n')
    output = tmp_path / "train.err"  # a file, not a pipe: nothing the trainer writes can block it
    process = subprocess.Popen([sys.executable, "-m", "agents.cli", "train", str(config), "--run-dir", str(tmp_path / "run")],
                               stdout=subprocess.DEVNULL, stderr=output.open("w"))
    log = tmp_path / "run" / "train_log.csv"
    deadline = time.monotonic() + 600  # a safety net: the event waited for is the log's 30th line
    while (not log.exists() or len(log.read_text().splitlines()) < 30) and time.monotonic() < deadline:
        assert process.poll() is None, output.read_text()[-2000:]
        time.sleep(0.2)
    assert len(log.read_text().splitlines()) >= 30
    process.send_signal(signal.SIGTERM)
    process.wait(timeout=600)
    err = output.read_text()
    assert "the training state is saved" in err
    state = torch.load(tmp_path / "run" / "training_state.pt", weights_only=False)
    assert state["step"] >= 29


def test_a_later_stage_starts_from_the_given_policy(tmp_path):
    first = Trainer(tiny_config(), tmp_path / "stage1", out=open("/dev/null", "w"))
    first.run()
    second = Trainer(tiny_config(init_checkpoint=str(tmp_path / "stage1" / "checkpoints" / "latest")), tmp_path / "stage2",
                     out=open("/dev/null", "w"))
    for name, tensor in first.actor.state_dict().items():
        assert torch.equal(second.actor.state_dict()[name], tensor), name


@pytest.mark.integration
def test_a_later_stage_may_start_from_a_policy_of_other_dynamics(tmp_path):
    first = Trainer(tiny_config("navigation"), tmp_path / "stage1", out=open("/dev/null", "w"))
    first.run()
    second = Trainer(tiny_config(init_checkpoint=str(tmp_path / "stage1" / "checkpoints" / "latest")), tmp_path / "stage2",
                     out=open("/dev/null", "w"))
    assert second.architecture.dt_s == pytest.approx(0.099)  # this run's dynamics, the first run's weights
    for name, tensor in first.actor.state_dict().items():
        assert torch.equal(second.actor.state_dict()[name], tensor), name


def test_a_later_stage_refuses_a_policy_of_other_networks(tmp_path):
    Trainer(tiny_config("reverse_transport"), tmp_path / "stage1", out=open("/dev/null", "w")).run()
    with pytest.raises(ConfigError, match="init_checkpoint"):
        Trainer(tiny_config(init_checkpoint=str(tmp_path / "stage1" / "checkpoints" / "latest")), tmp_path / "stage2",
                out=open("/dev/null", "w"))


def test_a_stage_from_a_training_state_takes_its_networks_and_this_runs_learning_rates(tmp_path):
    first = Trainer(tiny_config(), tmp_path / "stage1", out=open("/dev/null", "w"))
    first.run()
    second = Trainer(tiny_config(lr=5e-5, init_training_state=str(tmp_path / "stage1" / "training_state.pt")),
                     tmp_path / "stage2", out=open("/dev/null", "w"))
    for name, tensor in first.sac.critic.state_dict().items():
        assert torch.equal(second.sac.critic.state_dict()[name], tensor), name
    assert {g["lr"] for g in second.sac.actor_optimizer.param_groups} == {5e-5}
    assert second.step == 0 and second.buffer.size == 0


@pytest.mark.integration
def test_a_stage_from_a_training_state_refuses_another_architecture_of_the_same_shapes(tmp_path):
    Trainer(tiny_config(), tmp_path / "stage1", out=open("/dev/null", "w")).run()
    data = to_mapping(tiny_config(init_training_state=str(tmp_path / "stage1" / "training_state.pt")))
    data["architecture"]["potential"] = "goal_gated"
    with pytest.raises(ConfigError, match=r"architecture.potential = 'plain' there, 'goal_gated' here"):
        Trainer(from_mapping(TrainConfig, data), tmp_path / "stage2", out=open("/dev/null", "w"))


@pytest.mark.integration
def test_a_run_recorded_before_an_architecture_field_existed_continues_as_that_fields_default(tmp_path):
    """A config.json without architecture.interaction_graph ran on the disk graph: its state seeds a stage, its folder
    resumes (both were refused as another architecture when the field was added)."""
    Trainer(tiny_config(), tmp_path / "stage1", out=open("/dev/null", "w")).run()
    recorded = tmp_path / "stage1" / "config.json"
    older = json.loads(recorded.read_text())
    del older["architecture"]["interaction_graph"]
    recorded.write_text(json.dumps(older))
    Trainer(tiny_config(init_training_state=str(tmp_path / "stage1" / "training_state.pt")), tmp_path / "stage2",
            out=open("/dev/null", "w"))
    Trainer(tiny_config(), tmp_path / "stage1", out=open("/dev/null", "w"))
    data = to_mapping(tiny_config(init_training_state=str(tmp_path / "stage1" / "training_state.pt")))
    data["architecture"]["interaction_graph"] = "thinned"
    with pytest.raises(ConfigError, match=r"architecture.interaction_graph = 'disk' there, 'thinned' here"):
        Trainer(from_mapping(TrainConfig, data), tmp_path / "stage3", out=open("/dev/null", "w"))


@pytest.mark.integration
def test_a_stage_may_change_the_architecture_fields_it_names_and_no_others(tmp_path):
    Trainer(tiny_config(), tmp_path / "stage1", out=open("/dev/null", "w")).run()
    data = to_mapping(tiny_config(init_training_state=str(tmp_path / "stage1" / "training_state.pt")))
    data["architecture"].update(interconnection="own", separation_gain=50.0)
    data["sac"]["init_architecture_changes"] = ["interconnection", "separation_gain"]
    stage2 = Trainer(from_mapping(TrainConfig, data), tmp_path / "stage2", out=open("/dev/null", "w"))
    assert stage2.architecture.separation_gain == 50.0
    assert torch.equal(stage2.actor.state_dict()["mean.trunk_J.A.0"],
                       Trainer(tiny_config(), tmp_path / "stage1", out=open("/dev/null", "w")).actor.state_dict()["mean.trunk_J.A.0"])
    data["architecture"]["potential"] = "goal_gated"
    with pytest.raises(ConfigError, match=r"architecture.potential = 'plain' there, 'goal_gated' here"):
        Trainer(from_mapping(TrainConfig, data), tmp_path / "stage3", out=open("/dev/null", "w"))
    data["architecture"]["potential"] = "plain"
    data["sac"]["init_architecture_changes"] = ["potential"]
    with pytest.raises(ConfigError, match=r"sac.init_architecture_changes\[0\]"):
        from_mapping(TrainConfig, data)


@pytest.mark.integration
def test_a_refused_stage_leaves_its_run_folder_free_for_the_corrected_one(tmp_path):
    Trainer(tiny_config(), tmp_path / "stage1", out=open("/dev/null", "w")).run()
    data = to_mapping(tiny_config(init_training_state=str(tmp_path / "stage1" / "training_state.pt")))
    data["architecture"]["potential"] = "goal_gated"
    with pytest.raises(ConfigError, match="another architecture"):
        Trainer(from_mapping(TrainConfig, data), tmp_path / "stage2", out=open("/dev/null", "w"))
    assert not (tmp_path / "stage2" / "config.json").exists()
    data["architecture"]["potential"] = "plain"
    Trainer(from_mapping(TrainConfig, data), tmp_path / "stage2", out=open("/dev/null", "w"))
    assert (tmp_path / "stage2" / "config.json").exists()


def test_a_configured_radius_replaces_the_scenarios_in_training_and_evaluation(tmp_path):
    data = json.loads(json.dumps(TINY))
    data["scenario"] = {"name": "robotarium_navigation", "n_robots": 3, "episode_steps": 15, "r_comm_m": 0.3}
    trainer = Trainer(from_mapping(TrainConfig, data), tmp_path, out=open("/dev/null", "w"))
    assert trainer.env.r_comm_m == 0.3
    batch = trainer.env.reset()
    q = batch.states[..., :2]
    far = torch.cdist(q, q) >= 0.3
    assert not (batch.adjacency & far).any()


"""The co-simulation: world, agents and recorder as real processes over Zenoh, against the in-process team."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from agents.launcher import load_experiment, run_cosim
from agents.team_simulation import simulate_team_batched
from bus import codec
from bus.keys import RunKeys
from bus.recording import read_recording
from bus.session import declare_publisher
from configuration import ConfigError
from controllers.checkpoint import load_checkpoint, save_checkpoint
from controllers.numpy_runtime import PolicyRuntime
from tests.busy_loops import BusyLoops
from tests.crossing import write_crossing
from tests.conftest import ROBOTARIUM_DYNAMICS, patient_experiment, random_actor
from tests.intruder import Intruder
from world.contract import initial_layout

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    """A policy with random weights and the robotarium_navigation dynamics (the machinery, not a trained policy)."""
    folder = tmp_path_factory.mktemp("policy") / "checkpoint"
    save_checkpoint(folder, random_actor(seed=3, **ROBOTARIUM_DYNAMICS))
    return folder


def cosim(tmp_path, checkpoint, patient: bool = False, **overrides) -> dict:
    """``patient``: with PATIENT_DEADLINES, for what a run computes; otherwise the default deadlines."""
    settings = {"checkpoint": str(checkpoint), "robots": 4, "profile": "perfect", "seed": 5, "backend": "kinematic",
                "ticks": 100, **overrides}
    experiment = patient_experiment(tmp_path / "experiment") if patient else None
    return run_cosim(experiment, settings, out=open(os.devnull, "w"), runs_root=tmp_path)


def test_multi_process_run_reproduces_the_in_process_team_tick_by_tick(tmp_path, checkpoint):
    metrics = cosim(tmp_path, checkpoint, patient=True, run="equivalence",
                    barrier_certificate=False)  # the reference has no certificate
    world = np.load(Path(metrics["run_dir"]) / "world.npz")
    config, _ = load_experiment(None, {"checkpoint": str(checkpoint), "robots": 4, "seed": 5, "backend": "kinematic",
                                       "ticks": 100})
    starts, goals = initial_layout(config.world_config())
    actor = load_checkpoint(checkpoint, dtype=torch.float64).actor
    runtime = PolicyRuntime.load(Path(checkpoint) / "weights.npz")
    reference = simulate_team_batched(actor, starts, goals, 100, config.r_comm_m, runtime)
    assert world["poses"].shape == reference.shape == (101, 4, 3)
    assert np.abs(world["poses"][:, :, :2] - reference[:, :, :2]).max() < 1e-6
    assert np.abs(reference[-1, :, :2] - reference[0, :, :2]).max() > 0.05  # the robots did move
    assert metrics["deadline_misses"] == 0 and metrics["failed_robots"] == []
    assert all(not agent["torch_loaded"] and agent["max_rss_mb"] < 150 for agent in metrics["agents"])
    assert metrics["recording"]["recorder"]["end_of_run_heard"]  # the launcher's end-of-run sample passed its ACL


@pytest.mark.integration
def test_paper_profile_runs_repeat_exactly_with_the_same_seed(tmp_path, checkpoint):
    first = cosim(tmp_path / "a", checkpoint, patient=True, profile="paper", ticks=60, run="repeat")
    second = cosim(tmp_path / "b", checkpoint, patient=True, profile="paper", ticks=60, run="repeat")
    for key in ("success_rate", "collisions", "boundary_errors", "travel_distance_mean_m", "final_distance_mean_m",
                "link_fates", "per_robot"):
        assert first[key] == second[key], key
    assert first["link_fates"].get("dropped", 0) > 0 and first["link_fates"].get("delayed", 0) > 0


@pytest.mark.integration
def test_replay_recomputes_the_metrics_from_the_recording_alone(tmp_path, checkpoint):
    metrics = cosim(tmp_path, checkpoint, profile="paper", ticks=40, run="replayed")
    completed = subprocess.run([sys.executable, "-m", "agents.cli", "replay", str(Path(metrics["run_dir"]) / "run.mcap"),
                                "--json"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert completed.returncode == 0, completed.stderr
    replayed = json.loads(completed.stdout)
    for key in ("success_rate", "collisions", "boundary_errors", "deadline_misses", "travel_distance_mean_m",
                "final_distance_mean_m", "link_fates"):
        assert replayed[key] == pytest.approx(metrics[key]), key


@pytest.mark.integration
def test_an_agent_killed_mid_run_is_reported_failed_and_the_others_finish(tmp_path, checkpoint):
    result = {}

    def kill_agent_2_once_the_world_ticks():  # every robot is in the run by then (the world waited for them)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            logs = list(tmp_path.glob("*/logs/world.log"))
            if logs and "world: tick 0 " in logs[0].read_text():
                break
            time.sleep(0.05)
        out = subprocess.run(["pgrep", "-f", "agents.agent.*--robot 2 "], capture_output=True, text=True).stdout.split()
        for pid in out:
            os.kill(int(pid), signal.SIGKILL)
        result["killed"] = out

    killer = threading.Thread(target=kill_agent_2_once_the_world_ticks, daemon=True)
    killer.start()
    metrics = cosim(tmp_path, checkpoint, ticks=300, run="killed")
    killer.join()
    assert result["killed"], "no agent process was found to kill"
    assert metrics["failed_robots"] == [2]
    assert metrics["ticks"] == 300
    assert metrics["deadline_misses"] == 0  # nobody waited for the dead robot past a deadline
    world = np.load(Path(metrics["run_dir"]) / "world.npz")
    assert not world["alive"][-1, 2] and world["alive"][-1, [0, 1, 3]].all()
    assert np.abs(world["commands"][-1, 2]).max() == 0.0


@pytest.mark.integration
def test_a_robot_that_never_joins_is_failed_alone_and_the_others_wait_for_the_world(tmp_path, checkpoint):
    """The world waits start_deadline_s for its robots, then starts without the missing one; the robots that joined
    wait for it as long as the world is up, however long their own start took (a busy machine)."""
    killed = []

    def kill_agent_2_as_it_starts():
        deadline = time.monotonic() + 120
        while not killed and time.monotonic() < deadline:
            killed.extend(subprocess.run(["pgrep", "-f", "agents.agent.*--robot 2 "], capture_output=True,
                                         text=True).stdout.split())
        for pid in killed:
            os.kill(int(pid), signal.SIGKILL)

    killer = threading.Thread(target=kill_agent_2_as_it_starts, daemon=True)
    killer.start()
    experiment = tmp_path / "short_start.toml"
    experiment.write_text("[world]\nstart_deadline_s = 3.0\n")  # the agents' own start timeout is 3 s too
    settings = {"checkpoint": str(checkpoint), "robots": 4, "profile": "perfect", "seed": 5, "backend": "kinematic",
                "ticks": 60, "run": "never_joined"}
    metrics = run_cosim(experiment, settings, out=open(os.devnull, "w"), runs_root=tmp_path)
    killer.join()
    assert killed, "no agent process was found to kill"
    assert metrics["failed_robots"] == [2]
    assert metrics["ticks"] == 60
    world = np.load(Path(metrics["run_dir"]) / "world.npz")
    assert world["alive"][-1, [0, 1, 3]].all()


@pytest.mark.integration
def test_a_lockstep_run_beside_three_busy_loops_gives_its_idle_twins_metrics(tmp_path, checkpoint):
    """Default deadlines, the paper's impairments: a starved machine (3 spinning processes on 2 cores) slows the run
    but changes nothing it computes, and blames no robot."""
    idle = cosim(tmp_path / "idle", checkpoint, profile="paper", run="idle")
    with BusyLoops(3):
        busy = cosim(tmp_path / "busy", checkpoint, profile="paper", run="busy")
    assert busy["failed_robots"] == [] and busy["deadline_misses"] == 0
    for key in ("success_rate", "collisions", "travel_distance_mean_m", "final_distance_mean_m", "link_fates",
                "robots"):
        assert busy[key] == idle[key], key


@pytest.mark.integration
def test_garbage_and_foreign_messages_on_the_run_keys_are_counted_and_survived(tmp_path, checkpoint):
    def garbage(session, stop):  # robot 1's credentials: it may speak on its own keys only
        keys = RunKeys("garbage")
        publishers = [declare_publisher(session, keys.robot_round(1, r)) for r in (1, 2, 3)]
        foreign = codec.encode(codec.RoundMessage(codec.run_id("other"), 3, 1, 1, {codec.EVERYONE: np.zeros(6)}))
        sent = 0
        while not stop.is_set():
            for publisher in publishers:
                publisher.put(b"\xff garbage")
                publisher.put(foreign)
                sent += 2
            time.sleep(0.02)
        return sent

    with Intruder("garbage", garbage) as intruder:
        metrics = cosim(tmp_path, checkpoint, ticks=600, run="garbage")
    assert intruder.error is None and intruder.started.is_set(), intruder.error
    assert metrics["failed_robots"] == [] and metrics["ticks"] == 600
    drops = [agent["inbox_drops"].get("undecodable", 0) + agent["inbox_drops"].get("foreign_run", 0)
             for agent in metrics["agents"] if agent["robot"] != 1]
    assert all(d > 0 for d in drops), drops


@pytest.mark.integration
def test_ctrl_c_stops_every_process_within_5_s_and_leaves_a_readable_recording(tmp_path, checkpoint):
    process = subprocess.Popen([sys.executable, "-m", "agents.cli", "cosim", "--checkpoint", str(checkpoint), "--robots",
                                "3", "--backend", "kinematic", "--ticks", "100000", "--run", "ctrlc"], cwd=ROOT,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env={**os.environ, "PHMARL_RUNS": str(tmp_path)})
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not list((tmp_path / "cosim").glob("ctrlc-*/logs/world.log")):
        time.sleep(0.1)
    time.sleep(2.0)
    process.send_signal(signal.SIGINT)
    stopped = time.monotonic()
    process.communicate(timeout=30)
    leftover = subprocess.run(["pgrep", "-f", "--", "--run ctrlc"], capture_output=True, text=True).stdout.split()
    assert time.monotonic() - stopped < 5.0 + 1.0
    assert leftover == []
    recording = read_recording(next((tmp_path / "cosim").glob("ctrlc-*/run.mcap")))
    assert len(recording.ticks(codec.run_id("ctrlc"))["tick"]) > 10


def test_a_bad_experiment_file_names_the_key(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('robots = 4\n[world]\nbackend = "gazebo"\n')
    with pytest.raises(ConfigError, match="world.backend"):
        load_experiment(bad, {})
    completed = subprocess.run([sys.executable, "-m", "agents.cli", "cosim", str(bad)], cwd=ROOT, capture_output=True,
                               text=True, timeout=60)
    assert completed.returncode == 2 and "world.backend" in completed.stderr


def test_an_experiment_without_r_comm_uses_the_checkpoints_deployment_radius(tmp_path, checkpoint):
    import shutil

    recorded = tmp_path / "recorded"
    shutil.copytree(checkpoint, recorded)
    record = json.loads((recorded / "checkpoint.json").read_text())
    record["config"]["deployment"] = {"r_comm_m": 0.45}
    (recorded / "checkpoint.json").write_text(json.dumps(record))
    assert load_experiment(None, {"checkpoint": str(recorded)})[0].r_comm_m == 0.45
    assert load_experiment(None, {"checkpoint": str(recorded), "r_comm_m": 0.6})[0].r_comm_m == 0.6
    assert load_experiment(None, {"checkpoint": str(checkpoint)})[0].r_comm_m == 0.75  # none recorded


@pytest.mark.integration
def test_agents_behind_their_barrier_certificate_never_come_too_close(tmp_path):
    """Four robots of the shipped policy cross the arena's centre at once, head-on in pairs."""
    results = {}
    for barrier in ("false", "true"):
        experiment = write_crossing(tmp_path / f"crossing_{barrier}.toml", barrier == "true")
        results[barrier] = run_cosim(experiment, {"run": f"crossing_{barrier}"}, out=open(os.devnull, "w"),
                                     runs_root=tmp_path)
    assert results["false"]["collisions"] > 0, "unfiltered, the crossing must bring robots too close"
    filtered = results["true"]
    assert filtered["collisions"] == 0 and filtered["boundary_errors"] == 0
    assert all(agent["barrier"]["stops"] == 0 for agent in filtered["agents"])
    assert filtered["barrier_interventions"] > 0 and filtered["barrier_mean_change_m_s"] > 0
    assert filtered["min_separation_m"] > results["false"]["min_separation_m"]
    assert results["false"]["barrier_interventions"] is None  # no certificate ran


def test_a_malformed_profile_stops_the_run_before_any_process_starts(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("max_age_ticks = -3\n")
    completed = subprocess.run([sys.executable, "-m", "agents.cli", "cosim", "--profile", str(bad), "--ticks", "10",
                                "--backend", "kinematic"], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert completed.returncode == 2 and "max_age_ticks" in completed.stderr
    assert not (tmp_path / "runs").exists()


def test_stopping_names_the_members_it_had_to_kill_and_only_those(tmp_path):
    """A member that ignores SIGTERM is killed after its grace and named; one that ends on SIGTERM is not: the launcher
    reports a recorder it killed (its file unfinished) instead of leaving a user to guess from a cut-short file."""
    from agents.launcher import Launcher, Process
    stubborn = ("import signal, sys, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); "
                "print('ready', flush=True); time.sleep(120)")
    members = []
    for name, code in (("stubborn", stubborn), ("obedient", "import sys, time; print('ready', flush=True); time.sleep(120)")):
        popen = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE)
        assert popen.stdout.readline() == b"ready\n"  # its SIGTERM handler is set
        members.append(Process(name, popen, tmp_path / f"{name}.log"))
    killed = Launcher._stop(members, grace_s=1.0)
    assert [p.name for p in killed] == ["stubborn"]
    assert members[0].popen.returncode == -signal.SIGKILL and members[1].popen.returncode == -signal.SIGTERM

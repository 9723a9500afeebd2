"""A run that only its own members can steer, that fails loudly, and that never loses a user's data.

Each attack and fault found by trying a live run from outside has a test here: rejected (and counted where
a receiver can see it), a non-zero exit with its reason, or no process left.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from agents.launcher import run_cosim
from bus import codec
from bus.admission import Admission
from bus.keys import RunKeys
from bus.recording import read_recording
from bus.session import client_config, declare_publisher, open_session
from tests.conftest import patient_experiment
from tests.intruder import Intruder, WorldClock, find_agent

pytestmark = pytest.mark.integration  # hostile members against real runs: many processes: make test-all

ROOT = Path(__file__).resolve().parents[1]
CHECKPOINT = ROOT / "checkpoints" / "robotarium_navigation"
TICKS = 240


def run(tmp_path: Path, name: str, **overrides) -> dict:
    experiment = patient_experiment(tmp_path, name)  # what is admitted, not how fast: a flood may only slow the run
    settings = {"robots": 4, "backend": "kinematic", "ticks": TICKS, "profile": "perfect", "run": name, "seed": 3,
                "checkpoint": str(CHECKPOINT), **overrides}
    return run_cosim(experiment, settings, out=open(os.devnull, "w"), runs_root=tmp_path)


FIGURES = ("success_rate", "collisions", "boundary_errors", "deadline_misses", "travel_distance_mean_m",
           "final_distance_mean_m", "per_robot")


@pytest.fixture(scope="module")
def baseline(tmp_path_factory) -> dict:
    return run(tmp_path_factory.mktemp("baseline"), "hostile")


def assert_unchanged(metrics: dict, baseline: dict) -> None:
    for key in FIGURES:
        assert metrics[key] == baseline[key], key
    assert metrics["problems"] == [] and metrics["failed_robots"] == []


def publish_each(session, key: str, payloads, stop, every_ticks: int = 0, run: str = "hostile") -> int:
    """Publish ``payloads`` on ``key`` once, or with ``every_ticks`` again every that many of the run's world ticks
    until ``stop`` (paced by the run: a busy machine gets the same flood per tick as an idle one)."""
    publisher = declare_publisher(session, key)
    clock = WorldClock(session, run) if every_ticks else None
    sent = 0
    while not stop.is_set():
        for payload in payloads:
            publisher.put(payload)
            sent += 1
        if clock is None or not clock.wait(every_ticks, stop):
            break
    if clock is not None:
        clock.close()
    return sent


# ----- who may speak ---------------------------------------------------------------------------------------


def test_a_process_without_the_runs_credentials_cannot_join_its_bus(tmp_path, baseline):
    refused = {}

    def outsider(session, stop):  # the intruder's own session has robot 1's credentials; it opens others
        endpoint = find_agent("hostile", 1)[0]
        for label, credentials in (("none", ("", "")), ("wrong password", ("robot1", "guess"))):
            try:
                with open_session(client_config(endpoint, credentials)):
                    refused[label] = False
            except zenoh.ZError:
                refused[label] = True

    with Intruder("hostile", outsider):
        metrics = run(tmp_path, "hostile")
    assert refused == {"none": True, "wrong password": True}
    assert_unchanged(metrics, baseline)


def test_a_member_cannot_publish_on_another_members_keys(tmp_path, baseline):
    keys, rid = RunKeys("hostile"), codec.run_id("hostile")

    def impersonate(session, stop):  # robot 1 drives robot 0 at the wall and ends the run, or tries to
        forged = [(keys.command(0), codec.encode(codec.Command(rid, tick, 0, 0.2, 0.0))) for tick in range(TICKS)]
        forged.append((keys.world_report, codec.encode(codec.Report(rid, 0, codec.WORLD_SENDER, {"final": True, "ticks": 0}))))
        publishers = {key: declare_publisher(session, key) for key, _ in forged}
        clock = WorldClock(session, "hostile")
        while not stop.is_set():
            for key, payload in forged:
                publishers[key].put(payload)
            clock.wait(5, stop)
        clock.close()

    with Intruder("hostile", impersonate):
        metrics = run(tmp_path, "hostile")
    assert_unchanged(metrics, baseline)
    assert metrics["ticks"] == TICKS
    def commands_of_robot_0(metrics: dict) -> list[bytes]:
        recording = read_recording(Path(metrics["run_dir"]) / "run.mcap")
        return [payload for _, key, payload in recording.samples if key == keys.command(0)]

    assert commands_of_robot_0(metrics) == commands_of_robot_0(baseline)  # robot 0's own, nothing the intruder sent


# ----- what a member says on its own keys ---------------------------------------------------------------


def test_a_payload_that_claims_another_sender_than_its_key_is_dropped_and_counted(tmp_path, baseline):
    keys, rid = RunKeys("hostile"), codec.run_id("hostile")

    def spoof(session, stop):
        command = [codec.encode(codec.Command(rid, tick, 3, 0.2, 0.0)) for tick in range(0, TICKS, 2)]
        rounds = [codec.encode(codec.RoundMessage(rid, tick, 1, 3, {codec.EVERYONE: np.zeros(6)})) for tick in range(0, TICKS, 3)]
        commands, round_1 = declare_publisher(session, keys.command(1)), declare_publisher(session, keys.robot_round(1, 1))
        clock = WorldClock(session, "hostile")
        while not stop.is_set():
            for payload in command:
                commands.put(payload)
            for payload in rounds:
                round_1.put(payload)
            clock.wait(5, stop)
        clock.close()

    with Intruder("hostile", spoof):
        metrics = run(tmp_path, "hostile")
    assert_unchanged(metrics, baseline)
    assert metrics["world_inbox_drops"].get("spoofed", 0) > 0
    assert all(agent["inbox_drops"].get("spoofed", 0) > 0 for agent in metrics["agents"])


def test_oversized_and_future_round_messages_are_dropped_and_memory_stays_bounded(tmp_path, baseline):
    keys, rid = RunKeys("hostile"), codec.run_id("hostile")

    def flood(session, stop):
        big = codec.encode(codec.RoundMessage(rid, 3, 1, 1, {codec.EVERYONE: np.zeros(4000)}))  # 32 KiB
        future = [codec.encode(codec.RoundMessage(rid, tick, 1, 1, {codec.EVERYONE: np.zeros(6)}))
                  for tick in range(1000, 2500)]
        return publish_each(session, keys.robot_round(1, 1), [big] * 50 + future, stop, every_ticks=10)

    with Intruder("hostile", flood) as intruder:
        metrics = run(tmp_path, "hostile")
    assert_unchanged(metrics, baseline)
    others = [a for a in metrics["agents"] if a["robot"] != 1]
    assert all(a["inbox_drops"].get("oversized", 0) > 0 and a["inbox_drops"].get("outside_window", 0) > 0 for a in others)
    assert all(a["max_rss_mb"] < 150 for a in metrics["agents"])
    assert intruder.error is None
    refused = metrics["recording"]["recorder"]["not_decoded"]
    assert refused.get("oversized", 0) > 0 and refused.get("outside_window", 0) > 0, refused
    size, twin_size = (Path(m["run_dir"], "run.mcap").stat().st_size for m in (metrics, baseline))
    assert size < 2 * twin_size, (size, twin_size)


def test_the_recorder_keeps_what_a_receiver_would_refuse_out_of_the_record(tmp_path, baseline):
    keys, rid = RunKeys("hostile"), codec.run_id("hostile")
    everyone_close = np.zeros((4, 3))
    everyone_close[:, 0] = 0.01 * np.arange(4)
    forged = [codec.encode(codec.WorldTick(rid, tick, tick * 0.033, everyone_close, np.zeros((4, 2)), np.zeros((4, 2)),
                                           np.ones(4, dtype=bool))) for tick in range(TICKS + 1)]

    def poison(session, stop):  # robot 1 puts world ticks on its own round key: no receiver takes them
        return publish_each(session, keys.robot_round(1, 1), forged, stop, every_ticks=5)

    with Intruder("hostile", poison):
        metrics = run(tmp_path, "hostile")
    assert_unchanged(metrics, baseline)
    assert metrics["recording"]["recorder"]["not_decoded"].get("spoofed", 0) > 0
    recording = read_recording(Path(metrics["run_dir"]) / "run.mcap")
    assert not any(isinstance(codec.decode(payload), codec.WorldTick) for _, key, payload in recording.samples
                   if key != keys.world_tick)
    replayed = cli("replay", str(Path(metrics["run_dir"]) / "run.mcap"), "--json")
    assert replayed.returncode == 0, replayed.stderr
    assert json.loads(replayed.stdout)["success_rate"] == metrics["success_rate"]


def test_huge_link_reports_are_refused_by_the_recorder_and_it_keeps_up(tmp_path, baseline):
    keys, rid = RunKeys("hostile"), codec.run_id("hostile")
    decisions = np.zeros(65535, dtype=codec.LINK_DECISION)
    decisions["round"] = 1

    def flood(session, stop):
        return publish_each(session, keys.robot_links(1), [codec.encode(codec.LinkReport(rid, 5, decisions))] * 86, stop)

    with Intruder("hostile", flood) as intruder:
        metrics = run(tmp_path, "hostile")
    assert not intruder.thread.is_alive()
    assert_unchanged(metrics, baseline)
    recorder = metrics["recording"]["recorder"]
    assert recorder["not_decoded"].get("oversized", 0) > 0 and recorder["overflow"] == 0
    assert metrics["recording"]["ticks"] == TICKS + 1 and not metrics["recording"]["truncated"]


def test_replayed_and_corrupted_messages_change_nothing(tmp_path, baseline):
    keys = RunKeys("hostile")
    heard: list[tuple[str, bytes]] = []

    def replay_and_corrupt(session, stop):
        subscriber = session.declare_subscriber(keys.everything, lambda s: heard.append((str(s.key_expr), s.payload.to_bytes())))
        publishers = {key: declare_publisher(session, key) for key in
                      (keys.robot_round(1, 1), keys.robot_round(1, 2), keys.robot_round(1, 3), keys.command(1))}
        rng = np.random.default_rng(0)
        clock = WorldClock(session, "hostile")
        sent = 0
        while not stop.is_set():
            mine = [(k, p) for k, p in heard[-200:] if k in publishers]
            for key, payload in mine[-20:]:
                corrupted = bytearray(payload)
                corrupted[rng.integers(len(corrupted))] ^= 1 << int(rng.integers(8))
                publishers[key].put(payload)  # replayed as it was
                publishers[key].put(bytes(corrupted))  # one bit flipped
                sent += 2
            clock.wait(1, stop)
        subscriber.undeclare()
        clock.close()
        return sent

    with Intruder("hostile", replay_and_corrupt) as intruder:
        metrics = run(tmp_path, "hostile")
    assert intruder.result and intruder.result > 100
    assert_unchanged(metrics, baseline)
    drops = [a["inbox_drops"] for a in metrics["agents"] if a["robot"] != 1]
    assert all(d.get("undecodable", 0) > 0 and d.get("duplicate", 0) + d.get("outside_window", 0) > 0 for d in drops)


# ----- judging a sample (no bus needed) ---------------------------------------------------------------------


def tick_bytes(run: str, tick: int, robots: int, scale: float = 1.0) -> bytes:
    poses = np.zeros((robots, 3))
    poses[:, 0] = scale
    return codec.encode(codec.WorldTick(codec.run_id(run), tick, tick * 0.033, poses, np.zeros((robots, 2)),
                                        np.zeros((robots, 2)), np.ones(robots, dtype=bool)))


def test_a_tick_listing_the_wrong_number_of_robots_is_refused():
    admission = Admission("judged", 4, tick_s=0.033)
    assert admission.judge(RunKeys("judged").world_tick, tick_bytes("judged", 3, 1))[1] == "wrong_robot_count"
    assert admission.judge(RunKeys("judged").world_tick, tick_bytes("judged", 3, 4))[1] is None


def test_a_tick_of_extreme_positions_is_refused_as_implausible():
    admission = Admission("judged", 4, tick_s=0.033)
    assert admission.judge(RunKeys("judged").world_tick, tick_bytes("judged", 3, 4, scale=1e300))[1] == "implausible"


def test_a_bit_flipped_tick_index_is_refused():
    admission = Admission("judged", 4, tick_s=0.033)
    data = bytearray(tick_bytes("judged", 63, 4))
    data[codec.HEADER.size - 6] ^= 0x40  # a bit of the tick index: 63 -> 4194367 as in the attack
    assert admission.judge(RunKeys("judged").world_tick, bytes(data))[1] == "undecodable"
    resealed = bytearray(codec.unseal(tick_bytes("judged", 63, 4)))
    resealed[codec.HEADER.size - 6] ^= 0x40  # even with a valid checksum: its time says tick 63
    message, reason = admission.judge(RunKeys("judged").world_tick, codec.seal(resealed))
    assert message.tick == 4194367 and reason == "implausible"


def test_a_final_report_must_come_from_the_worlds_key():
    admission = Admission("judged", 4)
    report = codec.encode(codec.Report(codec.run_id("judged"), 0, codec.WORLD_SENDER, {"final": True, "ticks": 0}))
    assert admission.judge(RunKeys("judged").world_report, report)[1] is None
    assert admission.judge(RunKeys("judged").robot_round(1, 1), report)[1] == "spoofed"
    assert admission.judge(RunKeys("judged").command(1), report)[1] == "oversized"  # no report fits a command
    assert admission.judge("phmarl/judged/world/other", report)[1] == "unknown_key"


# ----- failing loudly ----------------------------------------------------------------------------------------


def cli(*arguments: str, cwd: Path = ROOT, timeout: float = 120, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "agents.cli", *arguments], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, **(env or {})})


def broken_checkpoint(tmp_path: Path, how: str) -> Path:
    folder = tmp_path / how
    shutil.copytree(CHECKPOINT, folder)
    weights = folder / "weights.npz"
    data = bytearray(weights.read_bytes())
    if how == "truncated":
        weights.write_bytes(bytes(data[: len(data) // 2]))
    elif how == "bit_flipped":
        data[len(data) // 2] ^= 0x10
        weights.write_bytes(bytes(data))
    return folder


@pytest.mark.parametrize("how", ["truncated", "bit_flipped"])
def test_a_damaged_checkpoint_fails_before_any_process_starts(tmp_path, how):
    done = cli("cosim", "--checkpoint", str(broken_checkpoint(tmp_path, how)), "--robots", "2", "--backend", "kinematic",
               "--ticks", "30", env={"PHMARL_RUNS": str(tmp_path / "runs")})
    assert done.returncode == 2 and "SHA-256" in done.stderr and done.stderr.count("\n") == 1
    assert not (tmp_path / "runs").exists()  # no process was started: none made the run's folder


@pytest.mark.parametrize("profile, says", [("probability = 1.5", "probability"), (None, "neither a built-in")])
def test_a_bad_or_missing_profile_fails_before_any_process_starts(tmp_path, profile, says):
    path = tmp_path / "profile.toml"
    if profile is not None:
        path.write_text(f'[[model]]\nkind = "bernoulli_loss"\n{profile}\n')
    done = cli("cosim", "--profile", str(path), "--robots", "2", "--backend", "kinematic", "--ticks", "30",
               env={"PHMARL_RUNS": str(tmp_path / "runs")})
    assert done.returncode == 2 and says in done.stderr and not (tmp_path / "runs").exists()


def test_a_dead_agent_makes_cosim_exit_non_zero_with_its_reason(tmp_path):
    def kill_robot_2(session, stop):
        WorldClock(session, "dying").wait(30, stop)  # mid-run: 30 of its 400 ticks
        for pid in subprocess.run(["pgrep", "-f", "agents.agent --run dying .*--robot 2 "], capture_output=True,
                                  text=True).stdout.split():
            os.kill(int(pid), signal.SIGKILL)

    with Intruder("dying", kill_robot_2):
        done = cli("cosim", "--checkpoint", str(CHECKPOINT), "--robots", "3", "--backend", "kinematic", "--ticks", "400",
                   "--run", "dying", env={"PHMARL_RUNS": str(tmp_path)})
    assert done.returncode == 1, done.stderr
    assert "agent_2 exited with code -9" in done.stderr and "FAILED ROBOTS [2]" in done.stdout


def test_a_dead_recorder_makes_cosim_exit_non_zero_and_replay_warns(tmp_path):
    def kill_recorder(session, stop):
        WorldClock(session, "unrecorded").wait(30, stop)  # mid-run: 30 of its 400 ticks
        for pid in subprocess.run(["pgrep", "-f", "bus.recorder --run unrecorded "], capture_output=True, text=True).stdout.split():
            os.kill(int(pid), signal.SIGKILL)

    with Intruder("unrecorded", kill_recorder):
        done = cli("cosim", "--checkpoint", str(CHECKPOINT), "--robots", "3", "--backend", "kinematic", "--ticks", "400",
                   "--run", "unrecorded", env={"PHMARL_RUNS": str(tmp_path)})
    assert done.returncode == 1 and "the recorder died" in done.stderr, done.stderr
    recording = next(tmp_path.glob("cosim/unrecorded-*/run.mcap"))
    replayed = cli("replay", str(recording))
    assert replayed.returncode == 1
    assert "warning: the recording is incomplete: it holds" in replayed.stderr and "of 401" in replayed.stderr


def test_replay_of_another_runs_recording_is_an_error(tmp_path, baseline):
    recording = Path(baseline["run_dir"]) / "run.mcap"
    done = cli("replay", str(recording), "--run", "someone_else")
    assert done.returncode == 2 and "no tick of run 'someone_else'" in done.stderr


# ----- no orphans ---------------------------------------------------------------------------------------------


def test_killing_the_launcher_leaves_no_process_after_5_s_and_a_finished_recording(tmp_path):
    launcher = subprocess.Popen([sys.executable, "-m", "agents.cli", "cosim", "--checkpoint", str(CHECKPOINT), "--robots",
                                 "3", "--backend", "kinematic", "--ticks", "100000", "--run", "orphans"], cwd=ROOT,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env={**os.environ, "PHMARL_RUNS": str(tmp_path)})
    wait_for_world_tick(tmp_path, 100, launcher)  # its PHMARL_RUNS
    launcher.kill()
    launcher.wait()
    killed = time.monotonic()
    while time.monotonic() - killed < 5.0 and subprocess.run(["pgrep", "-f", "--", "--run orphans"], capture_output=True).stdout:
        time.sleep(0.1)
    assert subprocess.run(["pgrep", "-af", "--", "--run orphans"], capture_output=True, text=True).stdout == ""
    path = next(tmp_path.glob("cosim/orphans-*/run.mcap"))
    recording = read_recording(path)
    log = (path.parent / "logs" / "recorder.log").read_text()
    assert not recording.truncated and len(recording.ticks(codec.run_id("orphans"))["tick"]) > 10, log


# ----- no silent data loss -------------------------------------------------------------------------------------


def test_export_into_a_non_empty_folder_keeps_the_users_file(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("my notes")
    done = cli("export", str(CHECKPOINT), "--robots", "2", "--out", str(out))
    assert done.returncode == 2 and "not empty" in done.stderr
    assert (out / "notes.txt").read_text() == "my notes" and sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    forced = cli("export", str(CHECKPOINT), "--robots", "2", "--out", str(out), "--force")
    assert forced.returncode == 2 and (out / "notes.txt").read_text() == "my notes"  # no previous package there


def test_force_replaces_a_previous_package_and_only_its_files(tmp_path):
    out = tmp_path / "package"
    assert cli("export", str(CHECKPOINT), "--robots", "2", "--out", str(out)).returncode == 0
    (out / "my_analysis.py").write_text("# mine")
    assert cli("export", str(CHECKPOINT), "--robots", "3", "--out", str(out)).returncode == 2
    assert cli("export", str(CHECKPOINT), "--robots", "3", "--out", str(out), "--force").returncode == 0
    assert json.loads((out / "policy_config.json").read_text())["robots"] == 3
    assert (out / "my_analysis.py").read_text() == "# mine"


def test_export_onto_a_file_is_a_one_line_error(tmp_path):
    target = tmp_path / "file.txt"
    target.write_text("x")
    done = cli("export", str(CHECKPOINT), "--robots", "2", "--out", str(target))
    assert done.returncode == 2 and "is a file" in done.stderr and done.stderr.count("\n") == 1
    assert target.read_text() == "x"


def test_the_launchers_progress_watcher_keeps_nothing(tmp_path):
    from bus.inbox import Inbox
    from bus.session import free_tcp_endpoint, router_config

    seen = []
    keys = RunKeys("watched")
    with open_session(router_config(free_tcp_endpoint())) as session:
        inbox = Inbox(session, [keys.world_tick], "watched", on_message=lambda m: seen.append(m.tick),
                      admission=Admission("watched", 4, tick_s=0.033), keep=False)
        publisher = declare_publisher(session, keys.world_tick)
        for tick in range(300):
            publisher.put(tick_bytes("watched", tick, 4))
        deadline = time.monotonic() + 5
        while len(seen) < 300 and time.monotonic() < deadline:
            time.sleep(0.01)
        inbox.close()
    assert seen == list(range(300)) and inbox.kept == 0


def test_a_recording_holding_ticks_of_another_team_size_still_replays(tmp_path):
    from bus.recorder import McapRecording

    keys = RunKeys("mixed")
    path = tmp_path / "run.mcap"
    recording = McapRecording(path, "mixed", 0.033)
    for tick in range(40):
        recording.write(keys.world_tick, tick_bytes("mixed", tick, 4), time.time_ns())
        if tick in (10, 11, 12):  # what an intruder once published: ticks listing one robot
            recording.write(keys.world_tick, tick_bytes("mixed", tick + 100, 1), time.time_ns())
    recording.close()
    ticks = read_recording(path).ticks(codec.run_id("mixed"))
    assert ticks["poses"].shape == (40, 4, 3) and ticks["tick"].tolist() == list(range(40))
    done = cli("replay", str(path), "--run", "mixed", "--json")
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["robots"] == 4


def test_an_agent_that_cannot_compute_a_step_stops_its_robot_and_counts_why():
    from agents.agent import Agent, AgentConfig
    from bus.session import free_tcp_endpoint, router_config

    config = AgentConfig(run="extreme", robot=0, checkpoint=CHECKPOINT, r_comm_m=0.28, robots=2, round_deadline_s=0.1)
    with open_session(router_config(free_tcp_endpoint())) as session:
        agent = Agent(config, session)
        try:
            poses = np.array([[1e300, -1e300, 0.0], [0.5, 0.0, 0.0]])
            world = codec.WorldTick(codec.run_id("extreme"), 0, 0.0, poses, np.zeros((2, 2)), np.zeros((2, 2)),
                                    np.array([True, False]))
            command = agent._step(0, world)
        finally:
            agent.inbox.close()
            agent.liveness.close()
    assert command.tolist() == [0.0, 0.0]
    assert sum(agent.unsafe_steps.values()) == 1, agent.unsafe_steps


def start_cosim(tmp_path: Path, run: str, ticks: int = 600) -> subprocess.Popen:
    """``phmarl cosim`` as a process of its own, with its temporary files (the run's passwords) under tmp_path/tmp."""
    (tmp_path / "tmp").mkdir()
    return subprocess.Popen([sys.executable, "-m", "agents.cli", "cosim", "--checkpoint", str(CHECKPOINT), "--robots", "3",
                             "--backend", "kinematic", "--ticks", str(ticks), "--run", run],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PHMARL_RUNS": str(tmp_path / "runs"), "TMPDIR": str(tmp_path / "tmp")})


def wait_for_world_tick(runs: Path, tick: int, launcher: subprocess.Popen) -> Path:
    """The run folder under ``runs`` (the launcher's PHMARL_RUNS), once its world's log says it reached ``tick``."""
    line = f"world: tick {tick} of"
    while launcher.poll() is None:
        logs = list(runs.rglob("logs/world.log"))
        if logs and line in logs[0].read_text():
            return logs[0].parent.parent
        time.sleep(0.05)
    raise AssertionError(f"the run ended before its world reached tick {tick}: {launcher.stderr.read()}")


def world_pid(run: str) -> int:
    found = subprocess.run(["pgrep", "-f", "--", f"-m world --config-json .*{run}"], capture_output=True, text=True).stdout.split()
    assert len(found) == 1, f"the world of run {run}: {found}"
    return int(found[0])


def test_a_killed_world_fails_the_run_with_exit_1_and_metrics_from_the_recording(tmp_path):
    launcher = start_cosim(tmp_path, "world_killed")
    run_dir = wait_for_world_tick(tmp_path / "runs", 100, launcher)
    os.kill(world_pid("world_killed"), signal.SIGKILL)
    _, stderr = launcher.communicate(timeout=120)
    assert launcher.returncode == 1, stderr
    assert "the world exited with code -9" in stderr and "Traceback" not in stderr
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert metrics["problems"][0].startswith("the world exited with code -9")
    assert 100 <= metrics["ticks"] < 600 and len(metrics["per_robot"]) == 3
    assert not list((tmp_path / "tmp").glob("phmarl-bus-*"))


def test_a_killed_launcher_leaves_no_credentials_behind(tmp_path):
    run = f"launcher_killed_{os.getpid()}"  # this suite's own: another suite's run beside it is not its member
    launcher = start_cosim(tmp_path, run)
    run_dir = wait_for_world_tick(tmp_path / "runs", 100, launcher)
    assert not list((tmp_path / "tmp").glob("phmarl-bus-*")), "the passwords' file outlived the router's start"
    launcher.kill()
    launcher.wait()
    assert not list((tmp_path / "tmp").glob("phmarl-bus-*"))
    deadline = time.monotonic() + 60  # the recorder notices, finishes its file and leaves; the others die with it
    while (members := subprocess.run(["pgrep", "-af", run], capture_output=True, text=True).stdout.strip()):
        assert time.monotonic() < deadline, f"a member of the killed launcher's run is still there: {members[:300]}"
        time.sleep(0.1)
    assert len(read_recording(run_dir / "run.mcap").ticks(codec.run_id(run))["tick"]) >= 100


def test_a_killed_recorder_fails_the_run_with_exit_1_and_the_worlds_metrics(tmp_path):
    launcher = start_cosim(tmp_path, "recorder_killed")
    run_dir = wait_for_world_tick(tmp_path / "runs", 100, launcher)
    found = subprocess.run(["pgrep", "-f", "bus.recorder --run recorder_killed"], capture_output=True, text=True).stdout.split()
    assert len(found) == 1, found
    os.kill(int(found[0]), signal.SIGKILL)
    _, stderr = launcher.communicate(timeout=120)
    assert launcher.returncode == 1 and "the recorder died (code -9)" in stderr and "Traceback" not in stderr, stderr
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert metrics["ticks"] == 600 and any(p.startswith("the recorder died") for p in metrics["problems"])
    assert not list((tmp_path / "tmp").glob("phmarl-bus-*"))


def hold_idle_connections(endpoint: str, count: int, stop) -> list:
    """Open ``count`` TCP connections to ``endpoint`` as soon as it listens, and hold them, saying nothing."""
    import socket
    host, port = endpoint.split("/", 1)[1].rsplit(":", 1)
    held = []
    while not stop.is_set() and len(held) < count:
        try:
            held.append(socket.create_connection((host, int(port)), timeout=1.0))
        except OSError:
            time.sleep(0.01)
    return held


def test_idle_connections_before_and_during_start_up_do_not_stall_the_run(tmp_path):
    import threading
    from bus.session import free_tcp_endpoint
    settings = {"checkpoint": str(CHECKPOINT), "robots": 4, "backend": "kinematic", "ticks": 120, "record": True}
    patient = patient_experiment(tmp_path / "experiment")  # a late command on a busy machine changes what a run computes
    twin = run_cosim(patient, dict(settings, run="idle_twin"), out=open(os.devnull, "w"), runs_root=tmp_path)
    endpoint = free_tcp_endpoint()
    stop, held = threading.Event(), []
    holder = threading.Thread(target=lambda: held.extend(hold_idle_connections(endpoint, 200, stop)), daemon=True)
    holder.start()  # before the router listens: the connections land as soon as it does
    try:
        attacked = run_cosim(patient, dict(settings, run="idle_twin", bus={"router": endpoint}), out=open(os.devnull, "w"),
                             runs_root=tmp_path / "attacked")
    finally:
        stop.set()
        holder.join()
        for connection in held:
            connection.close()
    assert len(held) == 200 and attacked["problems"] == [], attacked["problems"]
    assert attacked["deadline_misses"] == 0  # no member stalled for a patient deadline (30 s)
    for key in ("success_rate", "collisions", "travel_distance_mean_m", "final_distance_mean_m", "link_fates"):
        assert attacked[key] == twin[key], key


def test_the_routers_port_is_on_no_members_command_line(tmp_path):
    launcher = start_cosim(tmp_path, "port_hidden")
    wait_for_world_tick(tmp_path / "runs", 100, launcher)
    listing = subprocess.run(["pgrep", "-af", "port_hidden"], capture_output=True, text=True).stdout
    launcher.communicate(timeout=120)
    assert listing.count("\n") >= 4 and "127.0.0.1:" not in listing, listing


def test_link_reports_a_member_makes_up_or_repeats_leave_the_replayed_fates_the_live_ones(tmp_path, baseline):
    """Robot 1, on its own links key: decisions naming a robot 9 that does not exist, decisions about robot 2's receiving
    end (the pair (0, 2)), and a re-sent copy of each report robot 1's agent makes."""
    keys, rid = RunKeys("hostile"), codec.run_id("hostile")

    def decisions(pairs):
        rows = np.zeros(len(pairs), dtype=codec.LINK_DECISION)
        rows["sender"], rows["receiver"] = zip(*pairs)
        rows["round"], rows["fate"] = 1, 1
        return rows

    made_up = [codec.encode(codec.LinkReport(rid, tick, decisions(pairs))) for tick in range(0, TICKS, 3)
               for pairs in ([(9, 1)], [(0, 2)], [(0, 1), (0, 1)])]

    def poison(session, stop):
        publisher = declare_publisher(session, keys.robot_links(1))
        resent = set(made_up)  # its own samples come back to its subscriber too: re-send only the agent's, once each

        def resend(sample):
            payload = sample.payload.to_bytes()
            if payload not in resent:
                resent.add(payload)
                publisher.put(payload)

        subscriber = session.declare_subscriber(keys.robot_links(1), resend)
        sent = publish_each(session, keys.robot_links(1), made_up, stop, every_ticks=10)
        stop.wait()
        subscriber.undeclare()
        return sent

    with Intruder("hostile", poison) as intruder:
        metrics = run(tmp_path, "hostile")
    assert intruder.result and intruder.result > 0
    assert_unchanged(metrics, baseline)
    assert metrics["link_fates"] == baseline["link_fates"]
    refused = metrics["recording"]["recorder"]["not_decoded"]
    assert refused.get("unknown_robot", 0) > 0 and refused.get("spoofed", 0) > 0 and refused.get("duplicate", 0) > 0
    replayed = cli("replay", str(Path(metrics["run_dir"]) / "run.mcap"), "--json")
    assert replayed.returncode == 0, replayed.stderr
    assert json.loads(replayed.stdout)["link_fates"] == metrics["link_fates"]


def preempt_robot_1(session, stop):
    """Robot 1's password, not its process: a zero command for robot 1 on every tick, as soon as the tick is out."""
    keys, rid = RunKeys("hostile"), codec.run_id("hostile")
    publisher = declare_publisher(session, keys.command(1))
    sent = []

    def on_tick(sample):
        payload = sample.payload.to_bytes()
        for candidate in (payload, payload[:-64]):  # a signed run's tick carries the world's signature at its end
            try:
                tick = codec.decode(candidate, expected_run=rid).tick
            except codec.CodecError:
                continue
            publisher.put(codec.encode(codec.Command(rid, tick, 1, 0.0, 0.0)))
            sent.append(tick)
            return

    subscriber = session.declare_subscriber(keys.world_tick, on_tick)
    stop.wait()
    subscriber.undeclare()
    return len(sent)


def test_a_member_that_preempts_its_own_slot_wins_it_in_an_unsigned_run(tmp_path, baseline):
    with Intruder("hostile", preempt_robot_1) as intruder:
        metrics = run(tmp_path, "hostile")
    assert intruder.result and intruder.result > TICKS // 2
    # each tick is a race between robot 1's process and the intruder: the loser's command is refused as conflicting.
    # How many the intruder wins depends on the machine's load (idle: most; beside a busy CI: about half), not whether.
    assert metrics["world_inbox_drops"].get("conflicting", 0) > TICKS // 10
    robot_1, before = metrics["per_robot"][1], baseline["per_robot"][1]
    assert robot_1["travel_distance_m"] < 0.9 * before["travel_distance_m"], (robot_1, before)


def test_with_signed_messages_a_members_preemption_of_its_own_slot_is_refused(tmp_path, baseline):
    with Intruder("hostile", preempt_robot_1) as intruder:
        metrics = run(tmp_path, "hostile", bus={"signed": True})
    assert intruder.result and intruder.result > TICKS // 2
    assert_unchanged(metrics, baseline)
    assert metrics["world_inbox_drops"].get("unsigned", 0) > TICKS // 2
    assert (Path(metrics["run_dir"]) / "signing_keys.json").is_file()
    replayed = cli("replay", str(Path(metrics["run_dir"]) / "run.mcap"), "--json")
    assert replayed.returncode == 0 and json.loads(replayed.stdout)["success_rate"] == metrics["success_rate"]

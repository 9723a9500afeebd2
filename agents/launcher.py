"""``phmarl cosim``: world, agents and recorder as separate processes, supervised, in one run folder.

The launcher opens the run's Zenoh router (a Python session in router mode on a free loopback port),
starts the recorder, one agent process per robot and the world server, and shows the world's
progress. It stops everything when the world finishes, when the world fails, or on Ctrl-C (SIGTERM
to every process, SIGKILL to what is still there after STOP_GRACE_S; the recorder last, with the time
to write what it holds). An agent that dies is reported
and its robot stopped by the world; the others go on. The run folder (``runs/cosim/<run>-<time>``):
``experiment.json`` (every value) and the experiment file as given, ``run.mcap``, ``metrics.json``,
``trajectories.png``, ``world.npz`` and ``logs/`` (each process's output).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from agents.experiment import ExperimentConfig
from agents.failure import RunFailed
from agents.metrics import metrics_from_recording, team_metrics
from agents.trajectory_plot import plot_trajectories
from controllers.robot_runtime import BarrierRecord, load_checkpoint_policy
from bus import codec
from bus.access import RunAccess
from bus.admission import Admission
from bus.impairment.profile_files import load_profile
from bus.inbox import Inbox
from bus.keys import RunKeys
from bus.liveliness import WorldPresence
from bus.recorder import DRAIN_S, end_the_recording
from bus.recording import read_recording
from bus.results import ResultCollector
from bus.signing import KEYS_FILE, RunKeyPairs
from bus.session import ENDPOINT_VARIABLE, free_tcp_endpoint, open_session, router_config, uses_tls
from configuration import from_mapping, project_path, to_mapping
from configuration.child_processes import terminate_with_parent
from configuration.progress import Progress
from configuration.stop_flag import StopFlag
from configuration.threads import ONE_BLAS_THREAD
from configuration.toml_files import parse_toml

STOP_GRACE_S = 3.0
RECORDER_GRACE_S = DRAIN_S + 10.0
"""The recorder writes what is queued for up to DRAIN_S after SIGTERM, then finishes its file's index."""


def load_experiment(path: Path | None, overrides: dict) -> tuple[ExperimentConfig, str | None]:
    data, text = {}, None
    if path is not None:
        text = project_path(path).read_text()
        data = parse_toml(text, path)
    world = dict(data.get("world", {}))
    for key in ("backend", "mode", "ticks"):
        if overrides.get(key) is not None:
            world[key] = overrides.pop(key)
    data.update({k: v for k, v in overrides.items() if v is not None})
    if world:
        if "robots" in data:  # explicit starts and goals are checked against the team size while the table is read
            world.setdefault("n_robots", data["robots"])
        data["world"] = world
    return from_mapping(ExperimentConfig, data).resolved(), text


def recorder_counts(log: Path) -> dict:
    """The recorder's closing counts (the JSON of its last line), {} when it did not finish."""
    try:
        return json.loads(log.read_text().strip().splitlines()[-1])
    except (OSError, IndexError, ValueError):
        return {}


def last_error_line(log: Path, lines: int = 3) -> str:
    """The end of a process's log, shortened: its last ``lines`` non-empty lines, joined by ' | '."""
    try:
        tail = [line.strip() for line in log.read_text(errors="replace").splitlines() if line.strip()]
    except OSError:
        return "(no log)"
    return " | ".join(tail[-lines:]) or "(empty log)"


@dataclass(frozen=True)
class LocalShare:
    """Which of a run's members this host starts (the launcher of ``phmarl cosim``: all of them)."""

    world: bool = True
    recorder: bool = True
    robots: tuple[int, int] | None = None
    """Robots [first, last) started here; None: every robot."""

    def robot_indices(self, n_robots: int) -> list[int]:
        first, last = self.robots if self.robots is not None else (0, n_robots)
        return list(range(first, min(last, n_robots)))


def member_commands(config: ExperimentConfig, run_dir: Path, mcap_path: Path, world_result: Path) -> dict[str, list[str]]:
    """member -> the ``python -m`` arguments of its process, on whichever host it runs; the router's endpoint goes in
    its environment (bus.session.ENDPOINT_VARIABLE), not on its command line."""
    world_config = config.world_config()
    commands = {"recorder": ["bus.recorder", "--run", config.run, "--out", str(mcap_path),
                             "--tick-s", repr(world_config.control_period_s), "--robots", str(config.robots)],
                "world": ["world", "--config-json", json.dumps(to_mapping(world_config)),
                          "--result", str(world_result)]}
    for i in range(config.robots):
        commands[f"robot{i}"] = ["agents.agent", "--run", config.run, "--robot", str(i),
                                 "--checkpoint", str(Path(config.checkpoint).resolve()), "--r-comm", str(config.r_comm_m),
                                 "--profile", config.profile, "--seed", str(config.seed), "--robots", str(config.robots),
                                 "--control-period", str(world_config.control_period_s), "--round-deadline",
                                 str(config.round_deadline_s), "--start-timeout", str(world_config.start_deadline_s),
                                 "--summary", str(run_dir / "logs" / f"agent_{i}.json"),
                                 *(["--barrier-certificate"] if config.barrier_certificate else [])]
    return commands


@dataclass
class Process:
    name: str
    popen: subprocess.Popen
    log: Path


class Launcher:
    def __init__(self, config: ExperimentConfig, run_dir: Path, experiment_text: str | None = None,
                 out: TextIO = sys.stderr, share: LocalShare = LocalShare()):
        self.config, self.run_dir, self.out, self.share = config, Path(run_dir).resolve(), out, share
        self.started = time.monotonic()
        self.run_dir.mkdir(parents=True, exist_ok=True)
        (self.run_dir / "logs").mkdir(exist_ok=True)
        (self.run_dir / "experiment.json").write_text(json.dumps(to_mapping(config), indent=2) + "\n")
        if experiment_text is not None:
            (self.run_dir / "experiment.toml").write_text(experiment_text)
        self.processes: list[Process] = []
        self.interrupted = StopFlag()
        self.problems: list[str] = []
        """What went wrong, one line each: a process failed, the recorder died, the recording or the run is short."""
        self.world_failed = False
        """The world exited with an error or left without its result: the agents wait for no final report."""

    def _start(self, name: str, arguments: list[str], member: str, die_with_launcher: bool = True) -> Process:
        """``die_with_launcher``: the parent-death signal; False for a child that watches for the launcher itself."""
        log = self.run_dir / "logs" / f"{name}.log"
        handle = log.open("w")
        signing = {} if self.key_pairs is None else self.key_pairs.environment()
        signs = self.key_pairs is not None and member != "recorder"  # the recorder publishes nothing receivers judge
        popen = subprocess.Popen([sys.executable, "-m", *arguments], stdout=handle, stderr=subprocess.STDOUT,
                                 stdin=subprocess.PIPE if signs else subprocess.DEVNULL,
                                 env={**ONE_BLAS_THREAD, **os.environ, **self.access.environment(member),
                                      ENDPOINT_VARIABLE: self.endpoint, **signing},
                                 start_new_session=True,  # in the caller's folder: relative paths mean the same
                                 preexec_fn=terminate_with_parent if die_with_launcher else None)
        if signs:  # its private key, on its standard input only: never in its environment or on its command line
            popen.stdin.write(self.key_pairs.private_line(member))
            popen.stdin.close()
        process = Process(name, popen, log)
        self.processes.append(process)
        return process

    def _stop_all(self, session) -> None:
        """SIGTERM to every member, SIGKILL to one still there after STOP_GRACE_S; the recorder last, once the others
        are gone, with RECORDER_GRACE_S to write their last samples and finish its file. Between the two, this
        router puts the end-of-run sample (RunKeys.owner_end), behind everything the members sent in its queue to the
        recorder, which writes until it has come (on a busy machine the last ticks can still be on their way)."""
        members = [p for p in self.processes if p.name != "recorder"]
        self._stop(members, STOP_GRACE_S)
        recorders = [p for p in self.processes if p.name == "recorder"]
        if any(p.popen.poll() is None for p in recorders):
            end_the_recording(session, self.config.run)
        for recorder in self._stop(recorders, RECORDER_GRACE_S):
            self.problems.append(f"the recorder was killed, its file unfinished {RECORDER_GRACE_S:g} s after SIGTERM: "
                                 f"{last_error_line(recorder.log, lines=20)}")  # with its threads' stacks, dumped at 25 s

    @staticmethod
    def _stop(processes: list[Process], grace_s: float) -> list[Process]:
        """The processes it had to kill."""
        killed = []
        for process in processes:
            if process.popen.poll() is None:
                process.popen.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + grace_s
        for process in processes:
            try:
                process.popen.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                process.popen.kill()
                process.popen.wait()
                killed.append(process)
        return killed

    def run(self) -> dict:
        config, keys = self.config, RunKeys(self.config.run)
        world_config = config.world_config()
        bus = config.bus
        endpoint = self.endpoint = bus.router or free_tcp_endpoint()
        listen = bus.listen_endpoints if bus.router else (endpoint,)
        mcap_path = self.run_dir / "run.mcap"
        world_result = self.run_dir / "world.npz"
        progress = {"tick": -1}
        self.access = RunAccess(config.run, config.robots, credentials=Path(bus.credentials) if bus.credentials else None,
                                tls=uses_tls(listen))
        self.key_pairs = RunKeyPairs(self.access.members) if bus.signed else None
        if self.key_pairs is not None:  # public: replay and other readers of the run verify with them
            (self.run_dir / KEYS_FILE).write_text(self.key_pairs.verifier.as_json() + "\n")
        tls_folder = self.access.credentials if self.access.tls else None
        share = self.share
        with self.access, open_session(router_config(listen, tls_folder), self.access.router_settings()) as session:
            self.access.close()  # the router has read the passwords' file; members get theirs in their environment
            self.results = ResultCollector(session, config.run)
            world_presence = WorldPresence(session, keys)
            ticks_seen = Inbox(session, [keys.world_tick], config.run,
                               on_message=lambda m: progress.__setitem__("tick", max(progress["tick"], m.tick)),
                               admission=Admission(config.run, config.robots, tick_s=world_config.control_period_s,
                                                   windows={"tick": (world_config.ticks, 2)},
                                                   verifier=None if self.key_pairs is None else self.key_pairs.verifier),
                               current_tick=lambda: max(progress["tick"], 0), keep=False)
            commands = member_commands(config, self.run_dir, mcap_path, world_result)
            try:
                if config.record and share.recorder:
                    ready = self.run_dir / "logs" / "recorder.ready"
                    recorder = self._start("recorder", commands["recorder"] + ["--ready-file", str(ready),
                                           "--owner-ends-the-run"], "recorder", die_with_launcher=False)
                    self._wait_for(lambda: ready.exists(), recorder, "the recorder")
                agents = [self._start(f"agent_{i}", commands[f"robot{i}"], f"robot{i}") for i in share.robot_indices(config.robots)]
                if share.world and world_config.backend != "external":
                    world = self._start("world", commands["world"], "world")
                    self._supervise(world.popen.poll, world, agents, progress, world_config.ticks)
                else:
                    self._supervise(lambda: self._remote_world_state(world_presence), None, agents, progress,
                                    world_config.ticks)
                for agent in [] if self.world_failed else agents:  # agents end on the world's final report
                    try:
                        agent.popen.wait(timeout=10)
                    except subprocess.TimeoutExpired:
                        pass
                self._gather_remote_results(share, world_result)
            finally:
                self._stop_all(session)
                ticks_seen.close()
                world_presence.close()
                self.results.close()
        return self._results(mcap_path, world_result, world_config.control_period_s)

    def _remote_world_state(self, world: WorldPresence) -> int | None:
        """Like ``Popen.poll`` for a world this launcher did not start: None while it runs, 0 once its result is here,
        1 when it left without one; a world that never joins is an error after ``[bus] join_timeout_s``."""
        if self.results.get("world") is not None:
            return 0
        if world.gone:
            return 0 if self.results.wait_for(["world"], 5.0) == [] else 1
        if not world.seen and time.monotonic() - self.started > self.config.bus.join_timeout_s:
            raise RunFailed(f"no world joined run {self.config.run!r} within {self.config.bus.join_timeout_s:g} s "
                            f"(bus.join_timeout_s): start it on its host (phmarl host EXPERIMENT --role world) or, "
                            f"for world.backend = \"external\", a driver that honours world/contract.py "
                            f"(phmarl ros2-driver EXPERIMENT)")
        return None

    def _gather_remote_results(self, share: "LocalShare", world_result: Path) -> None:
        """Write what members on other hosts left on the bus (bus/results.py) where local members write theirs."""
        config = self.config
        remote_robots = [i for i in range(config.robots) if i not in share.robot_indices(config.robots)]
        wanted = [f"robot{i}" for i in remote_robots] + (["recorder"] if config.record and not share.recorder else [])
        missing = self.results.wait_for(wanted, timeout_s=min(30.0, config.bus.join_timeout_s))
        for member in missing:
            self.problems.append(f"{member} on another host left no result on the bus")
        for i in remote_robots:
            payload = self.results.get(f"robot{i}")
            if payload is not None:
                (self.run_dir / "logs" / f"agent_{i}.json").write_bytes(payload)
        if not world_result.exists() and self.results.get("world") is not None:
            world_result.write_bytes(self.results.get("world"))
        if config.record and not share.recorder and self.results.get("recorder") is not None:
            (self.run_dir / "logs" / "recorder.json").write_bytes(self.results.get("recorder"))

    def _wait_for(self, condition, process: Process, what: str, timeout_s: float = 60) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            if process.popen.poll() is not None:
                raise RunFailed(f"{what} exited before it was ready: {last_error_line(process.log)} (log: {process.log})")
            if time.monotonic() > deadline:
                raise RunFailed(f"{what} was not ready after {timeout_s} s; see {process.log}")
            time.sleep(0.02)

    def _supervise(self, world_poll, world: Process | None, agents: list[Process], progress: dict, ticks: int) -> None:
        """``world_poll``: the world's exit code, None while it runs (its process's, or _remote_world_state)."""
        reported_dead: set[str] = set()
        recorder = next((p for p in self.processes if p.name == "recorder"), None)
        with Progress(ticks, "cosim", "tick", stream=self.out) as bar:
            while world_poll() is None and not self.interrupted.is_set():
                for agent in agents:
                    if agent.popen.poll() not in (None, 0) and agent.name not in reported_dead:  # 0: ended with the run
                        reported_dead.add(agent.name)
                        self.problems.append(f"{agent.name} exited with code {agent.popen.returncode}: "
                                             f"{last_error_line(agent.log)}")
                        bar.write(f"{agent.name} exited with code {agent.popen.returncode}; the world stops its robot, "
                                  f"the others go on. {last_error_line(agent.log)} (log: {agent.log})")
                if recorder is not None and recorder.popen.poll() is not None and "recorder" not in reported_dead:
                    reported_dead.add("recorder")
                    self.problems.append(f"the recorder died (code {recorder.popen.returncode}): "
                                         f"{last_error_line(recorder.log)}")
                    bar.write(f"the recorder died (code {recorder.popen.returncode}); the run goes on unrecorded "
                              f"(log: {recorder.log})")
                bar.update_to(min(max(progress["tick"], 0), ticks),
                              f"{len([d for d in reported_dead if d != 'recorder'])} robots failed" if reported_dead else "")
                time.sleep(0.05)
        if self.interrupted.is_set():
            raise KeyboardInterrupt
        if world_poll() != 0:
            self.world_failed = True
            self.problems.append(f"the world exited with code {world.popen.returncode}: {last_error_line(world.log)} "
                                 f"(log: {world.log})" if world is not None
                                 else "the world on another host left without its result")

    def _results(self, mcap_path: Path, world_result: Path, control_period_s: float) -> dict:
        config = self.config
        if not world_result.exists():
            return self._results_without_the_world(mcap_path, control_period_s)
        link_fates: dict[str, int] = {}
        agent_summaries = []
        for i in range(config.robots):
            summary_path = self.run_dir / "logs" / f"agent_{i}.json"
            if summary_path.is_file():
                summary = json.loads(summary_path.read_text())
                agent_summaries.append(summary)
                for fate, count in summary["fates"].items():
                    link_fates[fate] = link_fates.get(fate, 0) + count
        world = np.load(world_result)
        report = json.loads(str(world["report"]))
        records = {s["robot"]: BarrierRecord(**s["barrier"]) for s in agent_summaries}
        barrier = held_s = None
        if config.barrier_certificate:
            barrier = BarrierRecord.total(list(records.values())).as_metrics()
            held_s = np.zeros(config.robots)  # a robot without a summary (its agent died) is not known to be held
            for robot, record in records.items():
                held_s[robot] = record.held_for_s(control_period_s)
        metrics = team_metrics(world["poses"], world["goals"], control_period_s, report["accounting"],
                               report["failed_robots"], link_fates, barrier, held_s)
        metrics["run_dir"] = str(self.run_dir)
        kept = ("robot", "ticks", "rejected", "barrier", "inbox_drops", "unsafe_steps", "contradicted_final_reports",
                "torch_loaded", "max_rss_mb", "network")
        metrics["agents"] = [{k: s.get(k) for k in kept} for s in agent_summaries]
        metrics["network"] = network_metrics(agent_summaries)
        metrics["world_inbox_drops"] = report.get("inbox_drops", {})
        if report["ticks"] < config.world.ticks:
            self.problems.append(f"the world ended early, at tick {report['ticks']} of {config.world.ticks}")
        for process in self.processes:
            if process.name.startswith("agent_") and process.popen.returncode not in (0, None) and not any(
                    line.startswith(f"{process.name} ") for line in self.problems):
                self.problems.append(f"{process.name} exited with code {process.popen.returncode}: "
                                     f"{last_error_line(process.log)}")
        last_links = None
        if config.record and mcap_path.exists():
            recording = read_recording(mcap_path)
            decisions = recording.link_decisions(codec.run_id(config.run))
            if len(decisions):
                last_links = decisions[decisions["tick"] == decisions["tick"].max()]
            recorded_ticks = len(recording.ticks(codec.run_id(config.run))["tick"])  # one per tick index
            metrics["recording"] = {"samples": len(recording.samples), "truncated": recording.truncated,
                                    "ticks": recorded_ticks, "recorder": recorder_counts(self.run_dir / "logs" / "recorder.log")}
            counts = metrics["recording"]["recorder"]
            if counts.get("overflow") or counts.get("unwritten"):
                self.problems.append(f"the recorder could not keep up: {counts.get('overflow', 0)} samples dropped, "
                                     f"{counts.get('unwritten', 0)} left unwritten at the end")
            if recording.truncated or recorded_ticks < report["ticks"] + 1:
                self.problems.append(f"the recording is incomplete: {recorded_ticks} of {report['ticks'] + 1} ticks"
                                     + (f", its file cut short ({recording.reader_error})" if recording.truncated else ""))
        elif config.record and not self.share.recorder:
            remote = self.run_dir / "logs" / "recorder.json"
            metrics["recording"] = {"host": "another", "recorder": json.loads(remote.read_text()) if remote.is_file() else {}}
        elif config.record:
            self.problems.append("the recording is missing: no run.mcap")
        plot_trajectories(world["poses"], world["goals"], self.run_dir / "trajectories.png",
                          f"{config.robots} robots, profile {config.profile}, {config.world.backend}", last_links)
        metrics["problems"] = list(self.problems)
        (self.run_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
        return metrics

    def _results_without_the_world(self, mcap_path: Path, control_period_s: float) -> dict:
        """The world left no result (it died): the metrics of the ticks it published, from the recording, with the reason
        in ``problems``; without a recorded tick the run failed before it began (RunFailed)."""
        config = self.config
        if not self.problems:
            self.problems.append("the world left no result (world.npz)")
        reason = "; ".join(self.problems)
        if not (config.record and mcap_path.exists()):
            raise RunFailed(f"{reason}; no recording to take the metrics from")
        recording, _ = read_recording(mcap_path).admitted(config.run, config.robots)
        ticks = recording.ticks(codec.run_id(config.run))
        if len(ticks["tick"]) == 0:
            raise RunFailed(f"{reason}; it published no tick")
        metrics = metrics_from_recording(recording, config.run, control_period_s)
        metrics["run_dir"] = str(self.run_dir)
        metrics["problems"] = [*self.problems, f"the metrics are the recording's: {len(ticks['tick'])} of "
                                               f"{config.world.ticks + 1} ticks"]
        order = np.argsort(ticks["tick"], kind="stable")
        plot_trajectories(ticks["poses"][order], ticks["goals"][-1], self.run_dir / "trajectories.png",
                          f"{config.robots} robots, profile {config.profile}, {config.world.backend} (the world died)", None)
        (self.run_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
        return metrics


def network_metrics(agent_summaries: list[dict]) -> dict:
    """The delay the network itself added, per robot: half the median round trip to the run's router that each
    agent measured before the run (bus/results.py); it comes on top of the impairment layer's delays."""
    one_way = {str(s["robot"]): s["network"]["one_way_ms"] for s in agent_summaries if s.get("network")}
    values = list(one_way.values())
    return {"one_way_delay_ms": one_way, "one_way_delay_ms_mean": float(np.mean(values)) if values else None,
            "one_way_delay_ms_max": max(values) if values else None,
            "method": "half the median round trip of queries to the run's router, timed on each agent's own clock"}


def runs_folder() -> Path:
    """Where run folders go: ``$PHMARL_RUNS/cosim``, by default ``runs/cosim``."""
    return Path(os.environ.get("PHMARL_RUNS", "runs")) / "cosim"


def preflight(config: ExperimentConfig) -> None:
    """Everything that can be checked before a process starts (each a one-line error): the checkpoint and its
    SHA-256, the profile, the world's config."""
    load_checkpoint_policy(project_path(config.checkpoint))
    load_profile(config.profile)
    config.world_config()


def run_cosim(path: Path | None, overrides: dict, out: TextIO = sys.stderr, runs_root: Path | None = None) -> dict:
    config, text = load_experiment(path, overrides)
    preflight(config)
    runs_root = runs_root or runs_folder()
    run_dir = runs_root / f"{config.run}-{time.strftime('%Y%m%d-%H%M%S')}"
    launcher = Launcher(config, run_dir, text, out=out)
    previous = signal.signal(signal.SIGINT, lambda *_: launcher.interrupted.set())
    try:
        return launcher.run()
    finally:
        signal.signal(signal.SIGINT, previous)


def replay(mcap_path: Path, run: str | None = None, control_period_s: float = 0.033) -> dict:
    """Metrics and the trajectory plot from a recording alone (written next to it), computed from the samples a live
    receiver would have admitted; ``refused`` counts the others by reason (a recorder before bus/record_admission.py
    kept them, or the file was edited)."""
    experiment = Path(mcap_path).with_name("experiment.json")
    settings = json.loads(experiment.read_text()) if experiment.is_file() else {}
    run = run or settings.get("run")
    if run is None:
        raise ValueError("--run: the recording's run name is needed (no experiment.json beside it)")
    recording, refused = read_recording(mcap_path).admitted(run, settings.get("robots") if settings.get("run") == run else None)
    ticks = recording.ticks(codec.run_id(run))
    if len(ticks["tick"]) == 0:
        raise ValueError(f"{mcap_path}: no tick of run {run!r} in it (another run's recording, or an empty one)")
    metrics = metrics_from_recording(recording, run, control_period_s)
    expected = settings.get("world", {}).get("ticks")
    held = len(ticks["tick"])
    metrics["recorded_ticks"], metrics["expected_ticks"] = held, None if expected is None else expected + 1
    metrics["incomplete"] = bool(recording.truncated or (expected is not None and held < expected + 1))
    metrics["refused"] = refused
    decisions = recording.link_decisions(codec.run_id(run))
    last = decisions[decisions["tick"] == decisions["tick"].max()] if len(decisions) else None
    plot_path = Path(mcap_path).with_name("replay_trajectories.png")
    order = np.argsort(ticks["tick"], kind="stable")
    plot_trajectories(ticks["poses"][order], ticks["goals"][-1], plot_path, f"replay of {Path(mcap_path).name}", last)
    metrics["plot"] = str(plot_path)
    return metrics

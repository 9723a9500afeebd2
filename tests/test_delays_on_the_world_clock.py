"""Delays in world ticks, as a network delivers them, alike in every place a robot runs.

A policy of 3 ticks (robotarium_navigation's dynamics) under a profile that delays every message by
exactly d ticks, d = 1..10: the message sent at tick s arrives at s + d, so at a policy tick t the
receiver uses the newest message that has arrived, the one of tick t - 3 ceil(d / 3); before any has
arrived it uses nothing (``stale``; for round 2 that lasts a step longer: a robot addresses round-2
messages only to the neighbours it heard in round 1); nothing is ``dropped``. The co-simulation (processes and Zenoh),
fast mode, the Robotarium package in the stand-in and the reference team decide the same links alike.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

from agents.fast_run import run_fast
from agents.launcher import load_experiment, run_cosim
from agents.team_simulation import simulate_team
from bus.impairment.receiver import LinkReceiver
from bus.recording import read_recording
from bus import codec
from controllers.checkpoint import save_checkpoint
from controllers.numpy_runtime import PolicyRuntime
from robotarium_bridge.export import export_package
from robotarium_bridge.rehearse import rehearse_package
from tests.conftest import ROBOTARIUM_DYNAMICS, patient_experiment, random_actor
from world.contract import initial_layout

pytestmark = pytest.mark.integration  # four implementations of a run, per delay: make test-all

PERIOD_TICKS = 3
TICKS = 43
"""15 policy steps (ticks 0, 3, ..., 42); the world's last tick, 43, starts none."""
ALL_IN_RANGE_M = 50.0
"""Every link exists: the decisions depend on the coordinates only, not on where the robots went."""
MAX_AGE_TICKS = 12
"""Fresh enough for the oldest message a 3-tick policy can be left with under delays of up to 10 ticks."""
ROBOTS = 4
DELAYS = range(1, 11)


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("policy") / "checkpoint"
    save_checkpoint(folder, random_actor(seed=3, **ROBOTARIUM_DYNAMICS))
    return folder


def delay_profile(folder: Path, delay_ticks: int) -> Path:
    path = folder / f"delay_{delay_ticks}.toml"
    path.write_text(f'name = "delay_{delay_ticks}"\nmax_age_ticks = {MAX_AGE_TICKS}\n\n[[model]]\nkind = "delay"\n'
                    f"probability = 1.0\nmin_ticks = {delay_ticks}\nmax_ticks = {delay_ticks}\n")
    return path


def settings(checkpoint: Path, profile: Path) -> dict:
    return {"checkpoint": str(checkpoint), "robots": ROBOTS, "profile": str(profile), "seed": 4, "backend": "kinematic",
            "ticks": TICKS, "r_comm_m": ALL_IN_RANGE_M, "barrier_certificate": False}


def as_rows(decisions) -> list[tuple]:
    """(tick, round, sender, receiver, fate, delay, age) of LinkDecision objects, sorted."""
    return sorted((d.tick, d.round, d.sender, d.receiver, d.fate, d.delay_ticks, d.age_ticks) for d in decisions)


class RecordingReceiver(LinkReceiver):
    """A LinkReceiver that also keeps what was offered and what was used, by (tick, round, sender)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.offered, self.used = {}, {}

    def receive(self, tick, round_index, offered, positions_m):
        used = super().receive(tick, round_index, offered, positions_m)
        self.offered.update({(tick, round_index, j): p for j, p in offered.items()})
        self.used.update({(tick, round_index, j): p for j, p in used.items()})
        return used


def expected_age_ticks(delay_ticks: int) -> int:
    return PERIOD_TICKS * math.ceil(delay_ticks / PERIOD_TICKS)


@pytest.mark.parametrize("delay_ticks", DELAYS)
def test_every_message_is_delayed_and_the_newest_arrived_one_is_used(tmp_path, checkpoint, delay_ticks, monkeypatch):
    import agents.team_simulation as team_simulation

    config, _ = load_experiment(None, settings(checkpoint, delay_profile(tmp_path, delay_ticks)))
    starts, goals = initial_layout(config.world_config())
    receivers: list[RecordingReceiver] = []
    team_links = team_simulation.team_links

    def recording_links(profile, seed, r_comm_m, n_robots, deadline_ms, keep_decisions=False):
        links = team_links(profile, seed, r_comm_m, n_robots, deadline_ms, keep_decisions)
        receivers.extend(RecordingReceiver(l.layer, l.receiver, keep_decisions=True) for l in links)
        return receivers

    monkeypatch.setattr(team_simulation, "team_links", recording_links)
    simulate_team(PolicyRuntime.load(checkpoint / "weights.npz"), starts, goals, TICKS, config.r_comm_m,
                  profile=config.profile, seed=config.seed)
    age = expected_age_ticks(delay_ticks)
    rows = as_rows(d for r in receivers for d in r.decisions)
    assert rows and not [row for row in rows if row[4] == "dropped"]
    for tick, round_index, sender, receiver, fate, delay, used_age in rows:
        assert delay == delay_ticks
        sent = receivers[receiver].offered.get((tick - age, round_index, sender))
        if sent is None:  # nothing has arrived yet: the first steps (round 2 starts a step later, once j has neighbours)
            assert fate == "stale" and (tick, round_index, sender) not in receivers[receiver].used
            assert tick < 2 * age
        else:
            assert (fate, used_age) == ("delayed", age), (tick, round_index, sender, receiver)
            used = receivers[receiver].used[(tick, round_index, sender)]
            assert np.array_equal(used, sent), "the receiver uses the sender's message of tick t - age, unchanged"
    assert sum(row[4] == "delayed" for row in rows) > len(rows) / 2


def cosim_decisions(tmp_path: Path, experiment: Path, checkpoint: Path, profile: Path) -> tuple[list[tuple], np.ndarray]:
    metrics = run_cosim(experiment, {**settings(checkpoint, profile), "run": "delays"},
                        out=open(os.devnull, "w"), runs_root=tmp_path / "cosim")
    assert metrics["deadline_misses"] == 0 and "missing" not in metrics["link_fates"], metrics
    assert metrics["problems"] == [], (metrics["problems"], metrics["recording"])
    run_dir = Path(metrics["run_dir"])
    recorded = read_recording(run_dir / "run.mcap").link_decisions(codec.run_id("delays"))
    rows = sorted((int(d["tick"]), int(d["round"]), int(d["sender"]), int(d["receiver"]), codec.FATES[int(d["fate"])],
                   int(d["delay"]), int(d["age"])) for d in recorded)
    return rows, np.load(run_dir / "world.npz")["poses"]


def package_decisions(tmp_path: Path, checkpoint: Path, profile: Path) -> list[tuple]:
    export_package(checkpoint, ROBOTS, tmp_path / "package", profile=str(profile), seed=4, r_comm_m=ALL_IN_RANGE_M,
                   iterations=TICKS, log_links=True)
    report = rehearse_package(tmp_path / "package")
    assert "metrics" in report, report
    return sorted(tuple(row) for row in report["metrics"]["link_decisions"])


@pytest.mark.parametrize("delay_ticks", DELAYS)
def test_cosimulation_fast_mode_package_and_reference_team_decide_alike(tmp_path, checkpoint, delay_ticks):
    profile = delay_profile(tmp_path, delay_ticks)
    experiment = patient_experiment(tmp_path)
    config, _ = load_experiment(experiment, settings(checkpoint, profile))
    starts, goals = initial_layout(config.world_config())
    reference_poses, links = simulate_team(PolicyRuntime.load(checkpoint / "weights.npz"), starts, goals, TICKS,
                                           config.r_comm_m, profile=config.profile, seed=config.seed)
    reference = as_rows(d for r in links for d in r.decisions)
    fast_log: list = []
    fast = run_fast(config, link_log=fast_log)
    cosim, cosim_poses = cosim_decisions(tmp_path, experiment, checkpoint, profile)
    steps = len(range(0, TICKS, PERIOD_TICKS))
    unheard_steps = expected_age_ticks(delay_ticks) // PERIOD_TICKS  # no round 2 before a robot has heard anyone
    assert len(reference) == ROBOTS * (ROBOTS - 1) * (3 * steps - unheard_steps)
    assert as_rows(fast_log) == reference
    assert cosim == reference
    assert package_decisions(tmp_path, checkpoint, profile) == reference
    assert fast["link_fates"] == {fate: sum(row[4] == fate for row in reference) for fate in {r[4] for r in reference}}
    assert np.abs(cosim_poses[:, :, :2] - reference_poses[:, :, :2]).max() < 1e-6  # and the same payloads were used

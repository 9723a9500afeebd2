"""Our own fuzzer on a live run: random, mutated, oversized, spoofed and replayed messages on every key.

The fuzzer holds robot 1's credentials (an insider: what one taken-over robot could send). On the keys
robot 1 owns its messages reach every receiver and are judged there; on every other key of the run the
router's access control refuses them. The run must end exactly as the same run without the fuzzer, with
nothing failed, every spoofed message counted, and bounded memory. Messages that are well formed, carry a
valid checksum and claim robot 1's own slots are not sent: telling those from robot 1 needs authenticated
publishers, not parsing (bus/admission.py).

    pytest tests/test_bus_fuzz.py                 # 4,000 messages
    make test-slow                                # and the long run: 100,000 messages
"""

from __future__ import annotations

import os
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from agents.launcher import run_cosim
from bus import codec
from bus.keys import RunKeys
from bus.session import declare_publisher
from tests.conftest import patient_experiment
from tests.intruder import Intruder

pytestmark = pytest.mark.integration  # a fuzzed run: make test-all

ROOT = Path(__file__).resolve().parents[1]
CHECKPOINT = ROOT / "checkpoints" / "robotarium_navigation"
KINDS = ("random", "mutated", "oversized", "spoofed", "replayed")
FIGURES = ("success_rate", "collisions", "boundary_errors", "deadline_misses", "travel_distance_mean_m",
           "final_distance_mean_m", "time_to_goal_mean_s", "per_robot", "link_fates")


def run(tmp_path: Path, name: str, ticks: int) -> dict:
    """A paper-profile run; a flood may slow it, never make a message late (tests/conftest.py PATIENT_DEADLINES)."""
    settings = {"robots": 4, "backend": "kinematic", "ticks": ticks, "profile": "paper", "run": name, "seed": 11,
                "checkpoint": str(CHECKPOINT)}
    return run_cosim(patient_experiment(tmp_path), settings, out=open(os.devnull, "w"), runs_root=tmp_path)


class Fuzzer:
    """``__call__(session, stop)``: hears the run, then publishes ``total`` messages, a kind at a time in turn."""

    def __init__(self, run: str, total: int, seed: int = 0, batch: int = 25, pause_s: float = 0.004):
        self.keys, self.rid, self.total = RunKeys(run), codec.run_id(run), total
        self.rng = np.random.default_rng(seed)
        self.batch, self.pause_s = batch, pause_s
        self.sent: Counter[str] = Counter()
        self.heard: list[tuple[str, bytes]] = []
        self.own = [self.keys.robot_round(1, r) for r in (1, 2, 3)] + [self.keys.command(1), self.keys.robot_links(1)]
        self.others = [self.keys.world_tick, self.keys.world_report, self.keys.command(0), self.keys.robot_round(2, 2),
                       self.keys.robot_round(3, 1), f"{self.keys.prefix}/alive/world/0"]

    def _message(self, kind: str) -> bytes:
        rng, rid = self.rng, self.rid
        tick = int(rng.integers(0, 400))
        if kind == "random":
            return rng.bytes(int(rng.integers(0, 2000)))
        if kind == "mutated" and self.heard:
            data = bytearray(self.heard[int(rng.integers(len(self.heard)))][1])
            if not data:  # an empty sample (the fuzzer hears its own too)
                return rng.bytes(8)
            for _ in range(int(rng.integers(1, 9))):
                data[int(rng.integers(len(data)))] = int(rng.integers(256))
            return bytes(data)
        if kind == "oversized":
            if rng.random() < 0.5:
                return codec.encode(codec.RoundMessage(rid, tick, 1, 1, {codec.EVERYONE: rng.normal(size=4000)}))
            return codec.encode(codec.LinkReport(rid, tick, np.zeros(4000, dtype=codec.LINK_DECISION)))
        if kind == "spoofed":
            other = int(rng.choice([0, 2, 3]))
            forged = [codec.Command(rid, tick, other, 0.2, 0.0),
                      codec.RoundMessage(rid, tick, int(rng.integers(1, 4)), other, {codec.EVERYONE: rng.normal(size=6)}),
                      codec.WorldTick(rid, tick, tick * 0.033, rng.normal(size=(4, 3)), np.zeros((4, 2)), np.zeros((4, 2)),
                                      np.ones(4, dtype=bool)),
                      codec.Report(rid, tick, codec.WORLD_SENDER, {"final": True, "ticks": tick})]
            return codec.encode(forged[int(rng.integers(len(forged)))])
        if kind == "replayed" and self.heard:
            return self.heard[int(rng.integers(len(self.heard)))][1]
        return rng.bytes(16)

    def _key(self, kind: str, payload: bytes) -> str:
        if kind == "replayed" and self.rng.random() < 0.5:
            origin = next((k for k, p in reversed(self.heard) if p == payload), None)
            if origin is not None:
                return origin  # on its own key: robot 1's are duplicates or late, others' the router refuses
        keys = self.own if self.rng.random() < 0.8 else self.others
        return keys[int(self.rng.integers(len(keys)))]

    def __call__(self, session, stop) -> Counter:
        subscriber = session.declare_subscriber(self.keys.everything,
                                                lambda s: self.heard.append((str(s.key_expr), s.payload.to_bytes()))
                                                if len(self.heard) < 5000 else None)
        publishers = {key: declare_publisher(session, key) for key in self.own + self.others}
        while len(self.heard) < 50 and not stop.is_set():
            time.sleep(0.01)
        step = 0
        while sum(self.sent.values()) < self.total and not stop.is_set():
            for _ in range(self.batch):
                kind = KINDS[step % len(KINDS)]
                step += 1
                payload = self._message(kind)
                key = self._key(kind, payload)
                if key not in publishers:
                    publishers[key] = declare_publisher(session, key)
                publishers[key].put(payload)
                self.sent[kind] += 1
            time.sleep(self.pause_s)
        subscriber.undeclare()
        return self.sent


def fuzz_and_compare(tmp_path: Path, total: int, ticks: int) -> tuple[dict, dict, Fuzzer]:
    baseline = run(tmp_path / "plain", "fuzzed", ticks)
    fuzzer = Fuzzer("fuzzed", total)
    with Intruder("fuzzed", fuzzer) as intruder:
        fuzzed = run(tmp_path / "fuzzed", "fuzzed", ticks)
    assert intruder.error is None, intruder.error
    return baseline, fuzzed, fuzzer


def check(baseline: dict, fuzzed: dict, fuzzer: Fuzzer, total: int) -> None:
    assert sum(fuzzer.sent.values()) >= total, f"the run ended before the fuzzer sent {total}: {fuzzer.sent}"
    assert fuzzed["problems"] == [] and fuzzed["failed_robots"] == []
    for key in FIGURES:
        assert fuzzed[key] == baseline[key], key
    others = [a for a in fuzzed["agents"] if a["robot"] != 1]
    for agent in others:
        drops = agent["inbox_drops"]
        assert drops.get("spoofed", 0) > 0 and drops.get("undecodable", 0) > 0 and drops.get("oversized", 0) > 0, drops
        assert agent["unsafe_steps"] == {} and agent["max_rss_mb"] < 150
    assert fuzzed["world_inbox_drops"].get("spoofed", 0) > 0


def test_a_short_fuzz_changes_nothing_and_is_counted(tmp_path):
    baseline, fuzzed, fuzzer = fuzz_and_compare(tmp_path, total=4000, ticks=600)
    check(baseline, fuzzed, fuzzer, 4000)


@pytest.mark.slow
def test_a_long_fuzz_of_100000_messages_changes_nothing_and_memory_stays_bounded(tmp_path):
    baseline, fuzzed, fuzzer = fuzz_and_compare(tmp_path, total=100_000, ticks=6000)
    check(baseline, fuzzed, fuzzer, 100_000)
    drops = Counter()
    for agent in fuzzed["agents"]:
        drops.update(agent["inbox_drops"])
    print(f"\nfuzz: sent {dict(fuzzer.sent)}; agents dropped {dict(drops)}; world dropped {fuzzed['world_inbox_drops']}; "
          f"recorder {fuzzed['recording']['recorder']}; agents' peak memory "
          f"{max(a['max_rss_mb'] for a in fuzzed['agents']):.0f} MB")

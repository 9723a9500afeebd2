"""The impairment layer: deterministic decisions, the paper profile's statistics, the models, what arrives when."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from bus import codec
from bus.impairment import ArrivalBuffer, ImpairmentLayer, link_report, load_profile
from bus.impairment.models.distance_loss import DistanceLoss
from bus.impairment.profile import profile_from_mapping
from configuration import ConfigError

ROOT = Path(__file__).resolve().parents[1]
LINK_TICKS = 10_000


def paper_decisions(seed: int = 3):
    layer = ImpairmentLayer(load_profile("paper"), seed, r_comm_m=0.75)
    return [layer.decide(tick, 1 + tick % 3, 0, 1, 0.3) for tick in range(LINK_TICKS)]


def decisions_in_a_process(seed: int, order: str) -> dict:
    result = subprocess.run([sys.executable, "-m", "tests.bus_peer", "decide", "paper", str(seed), order], cwd=ROOT,
                            capture_output=True, text=True, timeout=60, check=True)
    return json.loads(result.stdout)


def test_two_processes_with_the_same_seed_decide_identically_in_any_order():
    forwards, backwards = decisions_in_a_process(11, "forwards"), decisions_in_a_process(11, "backwards")
    assert forwards == backwards
    assert Counter(v[0] for v in forwards.values())["dropped"] > 0


def test_another_seed_decides_differently():
    assert decisions_in_a_process(11, "forwards") != decisions_in_a_process(12, "forwards")


def test_paper_loss_rate_is_one_in_ten():
    fates = Counter(d.fate for d in paper_decisions())
    assert abs(fates["dropped"] / LINK_TICKS - 0.1) <= 0.01


def test_paper_delays_are_uniform_on_one_to_ten_ticks():
    delays = [d.delay_ticks for d in paper_decisions() if d.delay_ticks]
    assert abs(len(delays) / LINK_TICKS - 0.1) <= 0.015
    counts = np.bincount(delays, minlength=11)[1:]
    assert counts.sum() == len(delays) and (counts > 0).all()
    expected = len(delays) / 10
    chi_square = float(((counts - expected) ** 2 / expected).sum())
    assert chi_square < 21.67  # 99th percentile of chi-square with 9 degrees of freedom


def test_paper_disturbance_has_variance_0_05():
    layer = ImpairmentLayer(load_profile("paper"), 5, r_comm_m=0.75)
    arrived = ArrivalBuffer(layer.max_age_ticks)
    noise = []
    for tick in range(LINK_TICKS):
        decision = layer.decide(tick, 1, 0, 1, 0.3)
        payload = np.zeros(6)
        used = layer.apply(decision, payload, arrived)
        if decision.fate == "disturbed":
            noise.append(used)
    noise = np.concatenate(noise)
    assert abs(len(noise) / 6 / LINK_TICKS - 0.1 * 0.9 * 0.9) <= 0.01
    assert abs(noise.var() - 0.05) <= 0.005 and abs(noise.mean()) <= 0.01


def test_a_delayed_link_uses_the_newest_message_that_has_arrived():
    layer = ImpairmentLayer(load_profile("paper"), 2, r_comm_m=0.75)
    arrived = ArrivalBuffer(layer.max_age_ticks)
    arrivals: dict[int, int] = {}  # sent tick -> arrival tick, of every message not lost
    seen = 0
    for tick in range(0, 1200, 3):  # a sender that steps every 3 ticks
        decision = layer.decide(tick, 3, 2, 0, 0.2)
        used = layer.apply(decision, np.full(4, float(tick)), arrived)
        if decision.fate != "dropped":
            arrivals[tick] = tick + decision.delay_ticks
        if decision.fate in ("dropped", "stale"):
            continue
        newest = max(s for s, a in arrivals.items() if a <= tick and tick - s <= layer.max_age_ticks)
        assert decision.age_ticks == tick - newest
        if "disturbed" not in decision.fate:
            assert used.tolist() == [float(newest)] * 4
        if decision.fate == "delayed":
            assert decision.age_ticks >= 3 and decision.age_ticks % 3 == 0
            seen += 1
    assert seen > 10


def test_a_delayed_message_with_nothing_fresh_arrived_is_stale_and_says_why():
    layer = ImpairmentLayer(load_profile("paper"), 2, r_comm_m=0.75)
    arrived = ArrivalBuffer(layer.max_age_ticks)
    decision = next(d for d in (layer.decide(t, 1, 0, 1, 0.1) for t in range(10, 500)) if d.fate == "delayed")
    assert layer.apply(decision, np.zeros(6), arrived) is None
    assert decision.fate == "stale" and "nothing_fresh_arrived" in decision.reasons


def test_a_message_older_than_max_age_ticks_is_never_used():
    profile = profile_from_mapping({"max_age_ticks": 4, "model": [{"kind": "delay", "probability": 1.0, "min_ticks": 5,
                                                                   "max_ticks": 5}]}, "late")
    layer = ImpairmentLayer(profile, 0, r_comm_m=1.0)
    arrived = ArrivalBuffer(layer.max_age_ticks)
    fates = []
    for tick in range(0, 60, 3):
        decision = layer.decide(tick, 1, 0, 1, 0.1)
        layer.apply(decision, np.zeros(6), arrived)
        fates.append(decision.fate)
    assert set(fates) == {"stale"}  # every message arrives 5 ticks late, older than the 4 allowed


def test_a_bad_max_age_names_the_key():
    with pytest.raises(ConfigError, match="max_age_ticks"):
        profile_from_mapping({"max_age_ticks": -1}, "bad")


def _link_step_losses(profile: dict, pairs: int = 40, steps: int = 300) -> np.ndarray:
    """(steps, pairs, 2 directions, 3 rounds) bool: lost, for robots 2k -> 2k + 1 and back at ticks 0, 3, 6, ..."""
    layer = ImpairmentLayer(profile_from_mapping(profile, "loss"), 7, r_comm_m=1.0)
    return np.array([[[[layer.decide(3 * step, r, a, b, 0.5).fate == "dropped" for r in (1, 2, 3)]
                       for a, b in ((2 * k, 2 * k + 1), (2 * k + 1, 2 * k))] for k in range(pairs)]
                     for step in range(steps)])


def test_paper_loss_removes_a_link_for_the_whole_step_in_both_directions_one_time_in_ten():
    lost = _link_step_losses({"model": [to_mapping_of_paper_loss()]})
    assert (lost == lost[..., :1]).all(), "the three rounds of a step share the link's fate"
    assert (lost[:, :, 0] == lost[:, :, 1]).all(), "both directions share it"
    links = lost[:, :, 0, 0]
    p, count = links.mean(), links.size  # 12000 independent link-steps
    assert abs(p - 0.1) <= 3 * math.sqrt(0.1 * 0.9 / count)
    consecutive = (links[1:] & links[:-1]).mean()  # independent between steps: P(lost twice) = 0.01
    assert abs(consecutive - 0.01) <= 3 * math.sqrt(0.01 * 0.99 / links[1:].size)


def to_mapping_of_paper_loss() -> dict:
    return next(m for m in load_profile("paper").as_dict()["model"] if m["kind"] == "bernoulli_loss")


def test_message_loss_decides_every_round_and_direction_on_its_own():
    lost = _link_step_losses({"model": [{"kind": "bernoulli_loss", "probability": 0.1, "scope": "message"}]})
    assert abs(lost.mean() - 0.1) <= 3 * math.sqrt(0.1 * 0.9 / lost.size)
    rounds_differ = (lost[..., 0] != lost[..., 1]).mean()  # 2 p (1 - p) = 0.18 for independent rounds
    assert abs(rounds_differ - 0.18) <= 3 * math.sqrt(0.18 * 0.82 / lost[..., 0].size)


def test_directed_link_step_loss_shares_rounds_but_not_directions():
    lost = _link_step_losses({"model": [{"kind": "bernoulli_loss", "probability": 0.1, "scope": "link_step",
                                         "undirected": False}]})
    assert (lost == lost[..., :1]).all()
    directions_differ = (lost[:, :, 0, 0] != lost[:, :, 1, 0]).mean()
    assert abs(directions_differ - 0.18) <= 3 * math.sqrt(0.18 * 0.82 / lost[:, :, 0, 0].size)


def test_links_at_or_beyond_r_comm_do_not_exist():
    layer = ImpairmentLayer(load_profile("perfect"), 0, r_comm_m=0.75)
    assert layer.decide(0, 1, 0, 1, 0.75).fate == "out_of_range"
    assert layer.decide(0, 1, 0, 1, 0.7499).fate == "delivered"


def test_gilbert_elliott_losses_come_in_bursts():
    profile = profile_from_mapping({"model": [{"kind": "gilbert_elliott", "p_good_to_bad": 0.05, "p_bad_to_good": 0.25,
                                               "loss_good": 0.0, "loss_bad": 1.0}]}, "bursty")
    layer = ImpairmentLayer(profile, 9, r_comm_m=1.0)
    lost = np.array([layer.decide(t, 1, 0, 1, 0.1).fate == "dropped" for t in range(LINK_TICKS)])
    # stationary loss p_gb / (p_gb + p_bg) = 1/6; mean burst 1 / p_bg = 4 ticks
    assert abs(lost.mean() - 1 / 6) < 0.03
    bursts = np.diff(np.flatnonzero(np.diff(np.r_[0, lost.astype(int), 0])))[::2]
    assert 3.0 < bursts.mean() < 5.0


def test_gilbert_elliott_state_does_not_depend_on_which_ticks_were_asked():
    profile = profile_from_mapping({"model": [{"kind": "gilbert_elliott", "loss_bad": 1.0}]}, "bursty")
    every = ImpairmentLayer(profile, 4, r_comm_m=1.0)
    sparse = ImpairmentLayer(profile_from_mapping({"model": [{"kind": "gilbert_elliott", "loss_bad": 1.0}]}, "b"), 4, 1.0)
    all_fates = [every.decide(t, 1, 0, 1, 0.1).fate for t in range(300)]
    assert [sparse.decide(t, 1, 0, 1, 0.1).fate for t in range(0, 300, 7)] == all_fates[::7]


def test_distance_loss_grows_towards_r_comm():
    model = DistanceLoss(max_probability=0.4, exponent=2.0)
    assert model.probability(0.0, 1.0) == 0.0
    assert model.probability(0.5, 1.0) == pytest.approx(0.1)
    assert model.probability(1.0, 1.0) == pytest.approx(0.4)


def test_latency_is_mean_plus_half_normal_jitter():
    profile = profile_from_mapping({"model": [{"kind": "latency", "mean_ms": 10.0, "jitter_ms": 3.0}]}, "latency")
    layer = ImpairmentLayer(profile, 1, r_comm_m=1.0)
    latency = np.array([layer.decide(t, 1, 0, 1, 0.1).latency_ms for t in range(LINK_TICKS)])
    assert latency.min() >= 10.0
    assert abs(latency.mean() - (10.0 + 3.0 * math.sqrt(2 / math.pi))) < 0.1


def test_built_in_profiles_load():
    assert [kind for kind, _ in load_profile("paper").models] == ["bernoulli_loss", "delay", "gaussian_disturbance"]
    assert load_profile("perfect").models == ()
    assert load_profile("heavy").max_delay_ticks == 20


def test_a_shipped_profile_file_loads_from_any_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    profile = load_profile("experiments/profiles/paper_disturbance_round2.toml")
    disturbance = dict(profile.models)["gaussian_disturbance"]
    assert disturbance.rounds == (2,) and disturbance.variance == 0.05


def test_a_bad_profile_names_the_key(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('[[model]]\nkind = "delay"\nprobability = 1.5\n')
    with pytest.raises(ConfigError, match=r"model\[0\]\.probability"):
        load_profile(path)


def test_an_unknown_model_names_the_allowed_ones(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('[[model]]\nkind = "wormhole"\n')
    with pytest.raises(ConfigError, match="bernoulli_loss"):
        load_profile(path)


def test_every_decision_goes_into_the_tick_report():
    layer = ImpairmentLayer(load_profile("paper"), 8, r_comm_m=0.75)
    decisions = [layer.decide(4, r, s, q, 0.5) for r in (1, 2, 3) for s in range(3) for q in range(3) if s != q]
    report = codec.decode(codec.encode(link_report("run", 4, decisions)))
    assert len(report.decisions) == len(decisions)
    assert [codec.FATES[int(f)] for f in report.decisions["fate"]] == [d.fate for d in decisions]
    assert report.decisions["delay"].tolist() == [d.delay_ticks for d in decisions]
    assert report.decisions["age"].tolist() == [d.age_ticks for d in decisions]


def test_a_message_later_than_the_round_deadline_is_dropped_as_late():
    profile = profile_from_mapping({"model": [{"kind": "latency", "mean_ms": 30.0, "jitter_ms": 0.0}]}, "slow")
    layer = ImpairmentLayer(profile, 1, r_comm_m=1.0)
    arrived = ArrivalBuffer(0)
    on_time = layer.decide(0, 1, 0, 1, 0.1)
    assert layer.apply(on_time, np.ones(4), arrived, deadline_ms=50.0) is not None
    late = layer.decide(1, 1, 0, 1, 0.1)
    assert layer.apply(late, np.ones(4), arrived, deadline_ms=20.0) is None
    assert late.fate == "dropped" and "late" in late.reasons

"""Applying a profile to one directed link: the decision pipeline and the bounded message history.

For the message of ``sender`` to ``receiver`` at (tick, round), on receive:

1. link existence: no link unless the robots are closer than r_comm (fate ``out_of_range``);
2. every model of the profile, in order, with its own counter-based draws, gives an effect
   (loss, delay k, noise, latency); effects combine: lost if any model loses it, the largest delay,
   independent noises add in variance, latencies add;
3. fate: ``dropped``; else ``delayed`` (the receiver uses the sender's message of tick - k from its
   bounded history; if that is not there, the message is ``dropped``), ``disturbed`` (zero-mean
   Gaussian noise on every float of the payload, itself drawn from the counters), both
   (``delayed_disturbed``), or ``delivered``.

The decision depends on (seed, tick, round, sender, receiver) and the distance only, never on the
arrival order or the time. The robots' own messages to themselves never travel.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from bus import codec
from bus.impairment.counter_rng import normals
from bus.impairment.model import Draws, Link, LinkEffect
from bus.impairment.profile import ImpairmentProfile

NOISE_STREAM = 10_000
"""Stream of the disturbance noise itself (model k uses stream k for its decisions)."""


@dataclass
class LinkDecision:
    tick: int
    round: int
    sender: int
    receiver: int
    fate: str
    delay_ticks: int = 0
    noise_std: float = 0.0
    latency_ms: float = 0.0
    reasons: list[str] = field(default_factory=list)


class MessageHistory:
    """The payloads a receiver got from each sender, per round, for the last ``horizon_ticks`` ticks."""

    def __init__(self, horizon_ticks: int):
        self.horizon_ticks = horizon_ticks
        self._payloads: dict[tuple[int, int], OrderedDict[int, np.ndarray]] = {}

    def store(self, sender: int, round_index: int, tick: int, payload: np.ndarray) -> None:
        if self.horizon_ticks <= 0:
            return
        ticks = self._payloads.setdefault((sender, round_index), OrderedDict())
        ticks[tick] = payload
        while ticks and next(iter(ticks)) <= tick - self.horizon_ticks - 1:
            ticks.popitem(last=False)

    def get(self, sender: int, round_index: int, tick: int) -> np.ndarray | None:
        return self._payloads.get((sender, round_index), {}).get(tick)


class ImpairmentLayer:
    def __init__(self, profile: ImpairmentProfile, seed: int, r_comm_m: float):
        self.profile, self.seed, self.r_comm_m = profile, int(seed), float(r_comm_m)

    @property
    def max_delay_ticks(self) -> int:
        return self.profile.max_delay_ticks

    def decide(self, tick: int, round_index: int, sender: int, receiver: int, distance_m: float) -> LinkDecision:
        decision = LinkDecision(tick=tick, round=round_index, sender=sender, receiver=receiver, fate="delivered")
        if not distance_m < self.r_comm_m:
            decision.fate = "out_of_range"
            return decision
        link = Link(tick=tick, round=round_index, sender=sender, receiver=receiver, distance_m=float(distance_m),
                    r_comm_m=self.r_comm_m)
        effect = LinkEffect()
        for stream, (_, model) in enumerate(self.profile.models):
            effect = effect.combine(model.decide(link, Draws(self.seed, link, stream)))
        decision.delay_ticks, decision.noise_std = effect.delay_ticks, effect.noise_std
        decision.latency_ms, decision.reasons = effect.latency_ms, effect.reasons
        if effect.dropped:
            decision.fate = "dropped"
        elif effect.delay_ticks and effect.noise_std:
            decision.fate = "delayed_disturbed"
        elif effect.delay_ticks:
            decision.fate = "delayed"
        elif effect.noise_std:
            decision.fate = "disturbed"
        return decision

    def apply(self, decision: LinkDecision, payload: np.ndarray, history: MessageHistory,
              deadline_ms: float | None = None) -> np.ndarray | None:
        """The payload the receiver uses under ``decision`` (None: nothing arrives); stores ``payload``.

        A delayed decision whose older message is not in the history becomes ``dropped`` (and says why);
        so does one whose latency exceeds ``deadline_ms`` (the receiver's round deadline): it is late.
        """
        history.store(decision.sender, decision.round, decision.tick, payload)
        if decision.fate in ("dropped", "out_of_range"):
            return None
        if deadline_ms is not None and decision.latency_ms > deadline_ms:
            decision.fate = "dropped"
            decision.reasons.append("late")
            return None
        used = payload
        if decision.delay_ticks:
            used = history.get(decision.sender, decision.round, decision.tick - decision.delay_ticks)
            if used is None:
                decision.fate = "dropped"
                decision.reasons.append("delayed_message_not_in_history")
                return None
        if decision.noise_std:
            noise = normals(self.seed, decision.tick, decision.round, decision.sender, decision.receiver, NOISE_STREAM,
                            used.size)
            used = used + decision.noise_std * noise.reshape(used.shape)
        return used


def link_report(run: str, tick: int, decisions: list[LinkDecision]) -> codec.LinkReport:
    """The bus message that reports ``decisions`` (each link's fate and delay) for one tick."""
    records = np.array([(d.sender, d.receiver, d.round, codec.FATE_CODES[d.fate], d.delay_ticks) for d in decisions],
                       dtype=codec.LINK_DECISION)
    return codec.LinkReport(run_id=codec.run_id(run), tick=tick, decisions=records)

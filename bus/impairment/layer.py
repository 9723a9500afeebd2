"""Applying a profile to one directed link: the decision pipeline and what a receiver has had arrive.

Time is the world tick (0.033 s on the Robotarium) everywhere: in the co-simulation, fast mode, the
Robotarium package and the reference team. For the message of ``sender`` to ``receiver`` sent at
(tick, round), on receive:

1. link existence: no link unless the robots are closer than r_comm (fate ``out_of_range``);
2. every model of the profile, in order, with its own counter-based draws, gives an effect
   (loss, delay d, noise, latency); effects combine: lost if any model loses it, the largest delay,
   independent noises add in variance, latencies add;
3. fate: ``dropped`` (the message never arrives: the link is gone for this message, or for the whole
   policy step under the link-per-step loss reading, bus/impairment/models/bernoulli_loss.py); else
   the message arrives at tick + d and goes into the receiver's :class:`ArrivalBuffer`. The receiver
   then uses the **newest message from that sender that has arrived**, whenever it was sent, if it
   is at most the profile's ``max_age_ticks`` old: with d = 0 that is this tick's message
   (``delivered``, or ``disturbed``: zero-mean Gaussian noise on every float of the payload, drawn
   from the counters); with d > 0 it is the sender's message of an earlier policy step (``delayed``,
   ``delayed_disturbed``; ``age_ticks`` says how old); if nothing fresh enough has arrived the
   receiver uses nothing (``stale``, reason ``nothing_fresh_arrived``).

A delay of d ticks on a policy that steps every k ticks is therefore what a network does: the
message arrives d ticks late, and the receiver, which reads its buffer only at its policy steps,
uses it from the first step at or after tick + d at which nothing newer has arrived.

The decision depends on (seed, tick, round, sender, receiver) and the distance only, never on the
arrival order or the time. The robots' own messages to themselves never travel.
"""

from __future__ import annotations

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
    """How late this tick's message arrives (0: now)."""
    age_ticks: int = 0
    """How many ticks before ``tick`` the message the receiver used was sent (0: this tick's)."""
    noise_std: float = 0.0
    latency_ms: float = 0.0
    reasons: list[str] = field(default_factory=list)


class ArrivalBuffer:
    """What one receiver has had arrive from each sender, per round: (sent tick, arrival tick, payload).

    Messages older than ``max_age_ticks`` are never used, so they are forgotten: the buffer holds at most
    ``max_age_ticks + 1`` messages per sender and round.
    """

    def __init__(self, max_age_ticks: int):
        self.max_age_ticks = int(max_age_ticks)
        self._messages: dict[tuple[int, int], list[tuple[int, int, np.ndarray]]] = {}

    def add(self, sender: int, round_index: int, sent_tick: int, arrival_tick: int, payload: np.ndarray) -> None:
        if arrival_tick - sent_tick > self.max_age_ticks:
            return  # it would arrive too old to be used
        messages = self._messages.setdefault((sender, round_index), [])
        messages.append((sent_tick, arrival_tick, payload))
        oldest = sent_tick - self.max_age_ticks
        messages[:] = [m for m in messages if m[0] >= oldest]

    def newest(self, sender: int, round_index: int, now_tick: int) -> tuple[int, np.ndarray] | None:
        """(sent tick, payload) of the newest message that has arrived by ``now_tick`` and is fresh enough."""
        best = None
        for sent, arrival, payload in self._messages.get((sender, round_index), ()):
            if arrival <= now_tick and now_tick - sent <= self.max_age_ticks and (best is None or sent > best[0]):
                best = (sent, payload)
        return best


class ImpairmentLayer:
    def __init__(self, profile: ImpairmentProfile, seed: int, r_comm_m: float):
        self.profile, self.seed, self.r_comm_m = profile, int(seed), float(r_comm_m)

    @property
    def max_age_ticks(self) -> int:
        return self.profile.freshness_ticks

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

    def apply(self, decision: LinkDecision, payload: np.ndarray, arrived: ArrivalBuffer,
              deadline_ms: float | None = None) -> np.ndarray | None:
        """The payload the receiver uses under ``decision`` (None: nothing), after putting ``payload`` into
        ``arrived`` (unless it is lost) for its arrival tick.

        A message whose latency exceeds ``deadline_ms`` (the receiver's round deadline) is ``dropped``
        as late; with nothing fresh enough in ``arrived`` the fate becomes ``stale``.
        """
        if decision.fate in ("dropped", "out_of_range"):
            return None
        if deadline_ms is not None and decision.latency_ms > deadline_ms:
            decision.fate = "dropped"
            decision.reasons.append("late")
            return None
        arrived.add(decision.sender, decision.round, decision.tick, decision.tick + decision.delay_ticks, payload)
        newest = arrived.newest(decision.sender, decision.round, decision.tick)
        if newest is None:
            decision.fate = "stale"
            decision.reasons.append("nothing_fresh_arrived")
            return None
        sent, used = newest
        decision.age_ticks = decision.tick - sent
        if decision.noise_std:
            noise = normals(self.seed, decision.tick, decision.round, decision.sender, decision.receiver, NOISE_STREAM,
                            used.size)
            used = used + decision.noise_std * noise.reshape(used.shape)
        return used


def link_report(run: str, tick: int, decisions: list[LinkDecision]) -> codec.LinkReport:
    """The bus message that reports ``decisions`` (each link's fate and delay) for one tick."""
    records = np.array([(d.sender, d.receiver, d.round, codec.FATE_CODES[d.fate], d.delay_ticks, d.age_ticks)
                        for d in decisions],
                       dtype=codec.LINK_DECISION)
    return codec.LinkReport(run_id=codec.run_id(run), tick=tick, decisions=records)

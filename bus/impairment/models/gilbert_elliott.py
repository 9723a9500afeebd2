"""Bursty loss: a two-state Markov channel per directed link (Gilbert-Elliott), stepped once per tick.

In state good a message is lost with ``loss_good``, in state bad with ``loss_bad``; between ticks the
channel goes good -> bad with ``p_good_to_bad`` and bad -> good with ``p_bad_to_good``. Every link
starts good at tick 0. The state at tick t is a function of the per-tick draws of ticks 1..t only,
so it is the same whichever ticks a receiver happened to decide; it is cached per link and walked
forward (or recomputed from tick 0 when asked about an earlier tick).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from bus.impairment.model import Draws, Link, LinkEffect
from configuration import bounds


@dataclass(frozen=True)
class GilbertElliottLoss:
    p_good_to_bad: float = field(default=0.05, metadata=bounds(0.0, 1.0))
    p_bad_to_good: float = field(default=0.3, metadata=bounds(0.0, 1.0))
    loss_good: float = field(default=0.0, metadata=bounds(0.0, 1.0))
    loss_bad: float = field(default=0.8, metadata=bounds(0.0, 1.0))
    max_delay_ticks = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "_states", {})  # (sender, receiver) -> (tick, bad)

    def bad_at(self, link: Link, draws: Draws) -> bool:
        key = (link.sender, link.receiver)
        tick, bad = self._states.get(key, (0, False))
        if tick > link.tick:
            tick, bad = 0, False
        while tick < link.tick:
            tick += 1
            u = draws.channel(tick)
            bad = (u >= self.p_bad_to_good) if bad else (u < self.p_good_to_bad)
        self._states[key] = (tick, bad)
        return bad

    def decide(self, link: Link, draws: Draws) -> LinkEffect:
        bad = self.bad_at(link, draws)
        lost = bool(draws()[0] < (self.loss_bad if bad else self.loss_good))
        return LinkEffect(dropped=lost, reasons=[f"burst_loss_{'bad' if bad else 'good'}"] if lost else [])

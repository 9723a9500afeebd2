"""Independent packet loss: each message on each link is lost with a fixed probability."""

from __future__ import annotations

from dataclasses import dataclass, field

from bus.impairment.model import Draws, Link, LinkEffect
from configuration import bounds


@dataclass(frozen=True)
class BernoulliLoss:
    probability: float = field(default=0.1, metadata=bounds(0.0, 1.0))
    max_delay_ticks = 0

    def decide(self, link: Link, draws: Draws) -> LinkEffect:
        lost = bool(draws()[0] < self.probability)
        return LinkEffect(dropped=lost, reasons=["loss"] if lost else [])

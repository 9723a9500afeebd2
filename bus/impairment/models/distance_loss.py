"""Distance-dependent loss: p(d) = max_probability (d / r_comm)^exponent for a link of length d."""

from __future__ import annotations

from dataclasses import dataclass, field

from bus.impairment.model import Draws, Link, LinkEffect
from configuration import bounds


@dataclass(frozen=True)
class DistanceLoss:
    max_probability: float = field(default=0.5, metadata=bounds(0.0, 1.0))
    exponent: float = field(default=2.0, metadata=bounds(0.0, 100.0))
    max_delay_ticks = 0

    def probability(self, distance_m: float, r_comm_m: float) -> float:
        ratio = min(max(distance_m / r_comm_m, 0.0), 1.0) if r_comm_m > 0 else 1.0
        return self.max_probability * ratio**self.exponent

    def decide(self, link: Link, draws: Draws) -> LinkEffect:
        lost = bool(draws()[0] < self.probability(link.distance_m, link.r_comm_m))
        return LinkEffect(dropped=lost, reasons=["distance_loss"] if lost else [])

"""Delay in ticks: with ``probability`` the receiver gets the sender's message from k ticks earlier,
k uniform on min_ticks..max_ticks (the paper: p 0.1, k in 1..10 ticks)."""

from __future__ import annotations

from dataclasses import dataclass, field

from bus.impairment.model import Draws, Link, LinkEffect
from configuration import ConfigError, bounds


@dataclass(frozen=True)
class TickDelay:
    probability: float = field(default=0.1, metadata=bounds(0.0, 1.0))
    min_ticks: int = field(default=1, metadata=bounds(1, 10_000))
    max_ticks: int = field(default=10, metadata=bounds(1, 10_000))

    def validate(self) -> None:
        if self.min_ticks > self.max_ticks:
            raise ConfigError(f"min_ticks: {self.min_ticks} is above max_ticks {self.max_ticks}")

    @property
    def max_delay_ticks(self) -> int:
        return self.max_ticks

    def decide(self, link: Link, draws: Draws) -> LinkEffect:
        happens, which = draws(2)
        if happens >= self.probability:
            return LinkEffect()
        k = self.min_ticks + int(which * (self.max_ticks - self.min_ticks + 1))
        return LinkEffect(delay_ticks=k, reasons=[f"delay_{k}"])

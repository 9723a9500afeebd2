"""Latency with jitter in milliseconds, for real-time runs: mean_ms + jitter_ms |N(0, 1)|.

In lockstep runs the world waits for everyone, so latency only shows in the reports; in real-time
runs a receiver holds the message for that long, and a message later than the round's deadline is
dropped by the receiver (reported as such)."""

from __future__ import annotations

from dataclasses import dataclass, field

from bus.impairment.model import Draws, Link, LinkEffect
from configuration import bounds


@dataclass(frozen=True)
class Latency:
    mean_ms: float = field(default=5.0, metadata=bounds(0.0, 60_000.0))
    jitter_ms: float = field(default=2.0, metadata=bounds(0.0, 60_000.0))
    max_delay_ticks = 0

    def decide(self, link: Link, draws: Draws) -> LinkEffect:
        return LinkEffect(latency_ms=self.mean_ms + self.jitter_ms * abs(float(draws.normals(1)[0])))

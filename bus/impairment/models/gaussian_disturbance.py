"""Additive Gaussian disturbance: with ``probability``, zero-mean noise of covariance ``variance`` I is
added to every float of the payload (round 1: the whole state x^j; round 2: dH^j/dx^i, Z^R, Z^J;
round 3: dH/dx^j); ``rounds`` limits which rounds it touches (the paper: p 0.1, variance 0.05)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from bus.impairment.model import Draws, Link, LinkEffect
from configuration import ConfigError, bounds


@dataclass(frozen=True)
class GaussianDisturbance:
    probability: float = field(default=0.1, metadata=bounds(0.0, 1.0))
    variance: float = field(default=0.05, metadata=bounds(0.0, None))
    rounds: tuple[int, ...] = field(default=(1, 2, 3), metadata=bounds(1, 3, min_length=1))
    max_delay_ticks = 0

    def validate(self) -> None:
        if len(set(self.rounds)) != len(self.rounds):
            raise ConfigError(f"rounds: {list(self.rounds)} repeats a round")

    def decide(self, link: Link, draws: Draws) -> LinkEffect:
        if link.round not in self.rounds or draws()[0] >= self.probability:
            return LinkEffect()
        return LinkEffect(noise_std=math.sqrt(self.variance), reasons=["disturbance"])

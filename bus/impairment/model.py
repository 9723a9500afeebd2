"""The plug-in shape of an impairment model: one file per model in ``bus/impairment/models``.

A model is a frozen dataclass of its parameters (validated from the profile's TOML table, errors
naming the key) with ``decide(link, draws) -> LinkEffect``. ``draws(count)`` returns uniforms that
are a pure function of (seed, tick, round, sender, receiver, the model's place in the profile):
models never hold a random state of their own. Stateful channels (Gilbert-Elliott) derive their
state from the per-tick draws of earlier ticks, so they too depend on nothing but the coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from bus.impairment.counter_rng import normals, uniforms


@dataclass(frozen=True)
class Link:
    """One directed link at one round of one tick."""

    tick: int
    round: int
    sender: int
    receiver: int
    distance_m: float
    r_comm_m: float


@dataclass
class LinkEffect:
    """What the models decided for a link; effects of several models combine (``combine``)."""

    dropped: bool = False
    delay_ticks: int = 0
    noise_std: float = 0.0
    """Standard deviation of the zero-mean Gaussian noise added to every float of the payload."""
    latency_ms: float = 0.0
    reasons: list[str] = field(default_factory=list)

    def combine(self, other: "LinkEffect") -> "LinkEffect":
        return LinkEffect(dropped=self.dropped or other.dropped, delay_ticks=max(self.delay_ticks, other.delay_ticks),
                          noise_std=float(np.hypot(self.noise_std, other.noise_std)),
                          latency_ms=self.latency_ms + other.latency_ms, reasons=self.reasons + other.reasons)


class Draws:
    """The counter-based draws of one model for one link (see :mod:`bus.impairment.counter_rng`)."""

    def __init__(self, seed: int, link: Link, stream: int):
        self.seed, self.link, self.stream = seed, link, stream

    def __call__(self, count: int = 1) -> np.ndarray:
        link = self.link
        return uniforms(self.seed, link.tick, link.round, link.sender, link.receiver, self.stream, count)

    def normals(self, count: int) -> np.ndarray:
        link = self.link
        return normals(self.seed, link.tick, link.round, link.sender, link.receiver, self.stream, count)

    def link_step(self, undirected: bool) -> float:
        """One uniform per link and policy step (the link's tick), shared by the step's three rounds; with
        ``undirected`` also by both directions of the pair."""
        link = self.link
        a, b = sorted((link.sender, link.receiver)) if undirected else (link.sender, link.receiver)
        return float(uniforms(self.seed, link.tick, 0, a, b, self.stream, 1)[0])

    def channel(self, tick: int) -> float:
        """One uniform per tick for the link's channel state, shared by the tick's rounds."""
        link = self.link
        return float(uniforms(self.seed, tick, 0, link.sender, link.receiver, self.stream, 1)[0])


class ImpairmentModel(Protocol):
    def decide(self, link: Link, draw: Draws) -> LinkEffect: ...

    @property
    def max_delay_ticks(self) -> int: ...

"""One robot's receiving end of every link to it: the one receive path of agents, fast mode and packages.

A :class:`LinkReceiver` is handed, per round, what came over the bus from each peer (``offered``:
sender -> payload, or None when the peer's message never came: lost by the bus itself, late, or the
peer dead) and returns what the robot's policy uses (sender -> payload). On the way, for every
sender within r_comm, it decides the link's fate with the impairment layer, keeps what arrives in
its :class:`~bus.impairment.layer.ArrivalBuffer`, counts fates (``missing`` for a message that
never came over the bus) and keeps the step's decisions for the link report.

Payloads are flat float64 vectors (the policy's layouts: controllers/robot_runtime.py). Numpy and
the standard library only: Robotarium packages ship it.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping

import numpy as np

from bus.impairment.layer import ArrivalBuffer, ImpairmentLayer, LinkDecision

MISSING = "missing"
"""Fate count of a message that never came over the bus (it has no impairment decision)."""


class LinkReceiver:
    def __init__(self, layer: ImpairmentLayer, receiver: int, deadline_ms: float | None = None,
                 keep_decisions: bool = True):
        """``deadline_ms``: the round deadline, for messages whose modelled latency makes them late (None: none);
        ``keep_decisions`` False counts fates only (nothing to take)."""
        self.layer, self.receiver, self.deadline_ms = layer, int(receiver), deadline_ms
        self.keep_decisions = keep_decisions
        self.arrived = ArrivalBuffer(layer.max_age_ticks)
        self.fates: Counter[str] = Counter()
        self.decisions: list[LinkDecision] = []
        """The decisions since the last ``take_decisions`` (out-of-range links left out)."""

    def receive(self, tick: int, round_index: int, offered: Mapping[int, np.ndarray | None],
                positions_m: np.ndarray) -> dict[int, np.ndarray]:
        """What the robot uses of ``offered`` (sender -> payload or None) in ``round_index`` of the step at ``tick``;
        ``positions_m`` (n, 2) are the robots' positions at that tick (link existence)."""
        used: dict[int, np.ndarray] = {}
        me = positions_m[self.receiver]
        for sender, payload in offered.items():
            if sender == self.receiver:
                continue
            distance = float(np.hypot(*(positions_m[sender] - me)))
            if payload is None:
                if distance < self.layer.r_comm_m:
                    self.fates[MISSING] += 1
                continue
            decision = self.layer.decide(tick, round_index, int(sender), self.receiver, distance)
            arriving = self.layer.apply(decision, payload, self.arrived, deadline_ms=self.deadline_ms)
            if decision.fate == "out_of_range":
                continue
            self.fates[decision.fate] += 1
            if self.keep_decisions:
                self.decisions.append(decision)
            if arriving is not None:
                used[int(sender)] = arriving
        return used

    def take_decisions(self) -> list[LinkDecision]:
        decisions, self.decisions = self.decisions, []
        return decisions


def total_fates(receivers: list[LinkReceiver]) -> dict[str, int]:
    """The fate counts of a whole team's receivers, summed, by fate name."""
    total: Counter[str] = Counter()
    for receiver in receivers:
        total.update(receiver.fates)
    return dict(sorted(total.items()))

"""What each agent does on receive, for a team computed in one process (controllers/three_rounds.team_rounds).

Numpy only: the sweep's fast mode uses it, and so do Robotarium packages, which run every robot's
policy on that robot's own impaired view of its neighbours.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from agents.wire import pack_round2, unpack_round2
from bus.impairment import ImpairmentLayer, LinkDecision, MessageHistory
from controllers.numpy_runtime import Round2Message


class LinkReceiver:
    """What a receiver does with one message on one directed link: decide its fate, apply it, count it."""

    def __init__(self, layer: ImpairmentLayer, deadline_ms: float):
        self.layer, self.deadline_ms = layer, deadline_ms
        self.fates: Counter[str] = Counter()

    def receive(self, tick: int, round_index: int, sender: int, receiver: int, distance_m: float, payload: np.ndarray,
                history: MessageHistory) -> tuple[np.ndarray | None, LinkDecision]:
        """(the payload the receiver uses or None, the decision); out-of-range links are not counted."""
        decision = self.layer.decide(tick, round_index, sender, receiver, distance_m)
        used = self.layer.apply(decision, payload, history, deadline_ms=self.deadline_ms)
        if decision.fate != "out_of_range":
            self.fates[decision.fate] += 1
        return used, decision


class ImpairedDelivery(LinkReceiver):
    """The ``deliver`` hook of controllers/three_rounds.team_rounds: every receiver's LinkReceiver, in one process."""

    def __init__(self, layer: ImpairmentLayer, n_robots: int, deadline_ms: float):
        super().__init__(layer, deadline_ms)
        self.histories = [MessageHistory(layer.max_delay_ticks) for _ in range(n_robots)]
        self.tick, self.positions = 0, np.zeros((n_robots, 2))

    def __call__(self, round_index: int, sender: int, receiver: int, payload):
        if payload is None:  # round 2: the sender does not count the receiver among its neighbours
            return None
        packed = pack_round2(payload) if isinstance(payload, Round2Message) else payload
        distance = float(np.linalg.norm(self.positions[sender] - self.positions[receiver]))
        used, _ = self.receive(self.tick, round_index, sender, receiver, distance, packed, self.histories[receiver])
        if used is None:
            return None
        return unpack_round2(used) if round_index == 2 else used

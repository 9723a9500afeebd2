"""What each agent does on receive, for a team computed in one process (controllers/three_rounds.team_rounds).

Numpy only: the sweep's fast mode uses it, and so do Robotarium packages, which run every robot's
policy on that robot's own impaired view of its neighbours.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from agents.wire import pack_round2, unpack_round2
from bus.impairment import ImpairmentLayer, MessageHistory
from controllers.numpy_runtime import Round2Message


class ImpairedDelivery:
    """The ``deliver`` hook of controllers/three_rounds.team_rounds, doing what each agent does on receive."""

    def __init__(self, layer: ImpairmentLayer, n_robots: int, r_comm_m: float, deadline_ms: float):
        self.layer, self.r_comm_m, self.deadline_ms = layer, r_comm_m, deadline_ms
        self.histories = [MessageHistory(layer.max_delay_ticks) for _ in range(n_robots)]
        self.fates: Counter[str] = Counter()
        self.tick, self.positions = 0, np.zeros((n_robots, 2))

    def __call__(self, round_index: int, sender: int, receiver: int, payload):
        if payload is None:  # round 2: the sender does not count the receiver among its neighbours
            return None
        packed = pack_round2(payload) if isinstance(payload, Round2Message) else payload
        distance = float(np.linalg.norm(self.positions[sender] - self.positions[receiver]))
        decision = self.layer.decide(self.tick, round_index, sender, receiver, distance)
        used = self.layer.apply(decision, packed, self.histories[receiver], deadline_ms=self.deadline_ms)
        if decision.fate != "out_of_range":
            self.fates[decision.fate] += 1
        if used is None:
            return None
        return unpack_round2(used) if round_index == 2 else used

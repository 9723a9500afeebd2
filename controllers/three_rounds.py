"""The per-robot three-round computation of paper Sec. IV-B: messages in, messages and action out.

:class:`RobotRounds` is one robot's side, round by round, with whatever reached it; the robot runtime
(controllers/robot_runtime.py) drives it in agents, fast mode and packages. :func:`team_rounds` wires
a whole team's rounds in one process, for the policy alone (the open-loop rollout, the equivalence
tests and benchmarks), with an optional ``deliver`` hook that sees every directed message and may
drop or replace it. Both use :mod:`controllers.numpy_runtime` and never import torch.

Round 1: i sends x^i; receives x^j from N^i (on the thinned graph, keeps the neighbours it is linked to).
Round 2: i sends {dH^i/dx^j, Z^R_ij, Z^J_ij} to each j; receives {dH^j/dx^i, Z^R_ji, Z^J_ji}.
Round 3: i sends dH/dx^i; receives dH/dx^j; computes its action.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers.numpy_runtime import (PHYSICAL_DIM, POSITION_DIM, NeighbourhoodTerms, PolicyRuntime, PortBlocks, Round2Message,
                                      linked_neighbours)

Deliver = Callable[[int, int, int, Any], Any]
"""deliver(round, sender, receiver, payload) -> payload to hand over, or None for a lost message."""


@dataclass(frozen=True)
class RejectedMessage:
    round: int
    sender: int
    reason: str


def check_radius(runtime: PolicyRuntime, r_comm_m: float | None) -> None:
    """Refuse a missing radius for a policy on the thinned interaction graph, which needs it."""
    if runtime.thinned_graph and r_comm_m is None:
        raise ValueError("r_comm_m: needed by a policy on the thinned interaction graph (it decides which "
                         "neighbours it hears are witnesses heard by both ends), got None")


class RobotRounds:
    """One robot's side of the protocol for one tick; call the methods in order.

    A received message of the wrong shape or with non-finite values is dropped (that neighbour is left
    out of the round, as if the message were lost) and recorded in ``rejected``; it never raises.
    """

    def __init__(self, runtime: PolicyRuntime, robot_id: int, r_comm_m: float | None = None):
        check_radius(runtime, r_comm_m)
        self.runtime = runtime
        self.robot_id = robot_id
        self.r_comm_m = r_comm_m
        self.rejected: list[RejectedMessage] = []
        self._state: np.ndarray | None = None
        self._terms: NeighbourhoodTerms | None = None
        self._blocks: PortBlocks | None = None

    def _accepted(self, round_index: int, received: Mapping[int, Any], check: Callable[[Any], str | None]) -> dict[int, Any]:
        accepted = {}
        for sender, payload in received.items():
            if sender == self.robot_id:
                continue
            reason = check(payload)
            if reason is None:
                accepted[sender] = payload
            else:
                self.rejected.append(RejectedMessage(round_index, sender, reason))
        return accepted

    @staticmethod
    def _array_problem(value: Any, shape: tuple[int, ...], what: str) -> str | None:
        array = value if isinstance(value, np.ndarray) else np.asarray(value)
        if array.shape != shape or array.dtype.kind not in "fiu":
            return f"{what} has shape {array.shape} and dtype {array.dtype}, expected numbers of shape {shape}"
        if not math.isfinite(array.sum()):  # NaN or inf anywhere (or a sum too large to be a real state)
            return f"{what} holds non-finite values"
        return None

    def _round2_problem(self, message: Any) -> str | None:
        if not isinstance(message, Round2Message):
            return f"expected a Round2Message, got {type(message).__name__}"
        return (self._array_problem(message.dH_dx, (PHYSICAL_DIM,), "dH_dx")
                or self._array_problem(message.z_r, (PHYSICAL_DIM,), "z_r")
                or self._array_problem(message.z_j, (PHYSICAL_DIM, PHYSICAL_DIM), "z_j"))

    def round1_message(self, state: np.ndarray) -> np.ndarray:
        """Start a tick with this robot's state x^i; returns the round-1 message (x^i itself)."""
        self._state = np.asarray(state, dtype=np.float64)
        self._terms = self._blocks = None
        return self._state

    def round2_messages(self, received: Mapping[int, np.ndarray]) -> dict[int, Round2Message]:
        """Round-1 messages of the neighbours (sender -> x^j) -> round-2 message for each of them."""
        if self._state is None:
            raise RuntimeError("round2_messages before round1_message")
        received = self._accepted(1, received, lambda x: self._array_problem(x, (self.runtime.state_dim,), "state"))
        neighbours = sorted(received)
        states = np.array([self._state] + [received[j] for j in neighbours], dtype=np.float64)
        heard = states
        if self.runtime.thinned_graph:
            rows = [0] + linked_neighbours(states[:, :POSITION_DIM], self.r_comm_m)
            states, neighbours = states[rows], [neighbours[row - 1] for row in rows[1:]]
        self._terms = self.runtime.neighbourhood_terms([self.robot_id, *neighbours], states, heard)
        return {j: self._terms.message_to(j) for j in neighbours}

    def round3_message(self, received: Mapping[int, Round2Message]) -> np.ndarray:
        """Round-2 messages of the neighbours -> dH/dx^i, the round-3 message."""
        if self._terms is None:
            raise RuntimeError("round3_message before round2_messages")
        self._blocks = self.runtime.port_blocks(self._terms, self._accepted(2, received, self._round2_problem))
        return self._blocks.dH_dx

    def mean_action(self, received: Mapping[int, np.ndarray]) -> np.ndarray:
        """Round-3 messages of the neighbours -> pre-tanh mean mu^i (2,); squash with ``runtime.squash``."""
        if self._blocks is None:
            raise RuntimeError("mean_action before round3_message")
        received = self._accepted(3, received, lambda g: self._array_problem(g, (PHYSICAL_DIM,), "dH_dx"))
        return self.runtime.mean_action(self._state, self._blocks, received)


@dataclass
class TeamRoundsResult:
    mean: np.ndarray  # (n, 2) pre-tanh mu
    action: np.ndarray  # (n, 2) s tanh(mu)
    dH_dx: np.ndarray  # (n, 4)
    rejected: dict[int, list[RejectedMessage]]  # receiver id -> messages it dropped as malformed


def team_rounds(runtime: PolicyRuntime, states: np.ndarray, adjacency: np.ndarray,
                deliver: Deliver | None = None, robot_ids: Sequence[int] | None = None,
                r_comm_m: float | None = None) -> TeamRoundsResult:
    """Run the three rounds for a team in-process: ``states`` (n, d), symmetric bool ``adjacency`` (n, n), the
    disk graph of radius ``r_comm_m`` for a policy on the thinned graph (which needs the radius)."""
    n = len(states)
    ids = list(range(n)) if robot_ids is None else list(robot_ids)
    robots = [RobotRounds(runtime, robot_id, r_comm_m) for robot_id in ids]
    links = [[b for b in range(n) if b != a and adjacency[a, b]] for a in range(n)]

    def exchange(round_index: int, outgoing: Callable[[int, int], Any]) -> list[dict[int, Any]]:
        inboxes: list[dict[int, Any]] = [{} for _ in range(n)]
        for a in range(n):
            for b in links[a]:
                payload = outgoing(a, b)
                if deliver is not None:
                    payload = deliver(round_index, ids[a], ids[b], payload)
                if payload is not None:
                    inboxes[b][ids[a]] = payload
        return inboxes

    round1 = [robot.round1_message(state) for robot, state in zip(robots, states)]
    inbox = exchange(1, lambda a, b: round1[a])
    round2 = [robot.round2_messages(received) for robot, received in zip(robots, inbox)]
    inbox = exchange(2, lambda a, b: round2[a].get(ids[b]))
    round3 = [robot.round3_message(received) for robot, received in zip(robots, inbox)]
    inbox = exchange(3, lambda a, b: round3[a])
    mean = np.array([robot.mean_action(received) for robot, received in zip(robots, inbox)])
    return TeamRoundsResult(mean=mean, action=runtime.squash(mean), dH_dx=np.array(round3),
                            rejected={robot.robot_id: robot.rejected for robot in robots if robot.rejected})

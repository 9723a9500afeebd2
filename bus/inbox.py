"""The receiving end of the bus: decode every sample, keep what is valid, count what is dropped.

An Inbox subscribes to key expressions of one run. With an :class:`~bus.admission.Admission` (what
agents and the world use) every sample is judged by its key, its size, its decoding, its sender and
its tick's window (bus/admission.py); without one it is only decoded with the run's id. A refused
sample is dropped and counted by reason, never raised. Admitted messages are kept by their
:class:`Slot` (kind, tick, round, sender) until taken, one per slot: a repeat is counted as
``duplicate``, a different message for a filled or taken slot as ``conflicting``, and the first is
kept. ``wait_for`` blocks until a condition on them holds or a deadline passes. ``keep=False``: only
the callback sees the messages (a watcher that must not grow).

``collect_round`` is an agent's side of a round: it waits until every live peer has published the
round (or the deadline passes) and takes what came, peer by peer. :class:`BusLinkReceiver` is an
agent's whole receive path in one object: that collection, then the decisions, the arrival buffer and
the fate counts of bus/impairment/receiver.LinkReceiver, which fast mode and packages use alone.
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable
from typing import NamedTuple

import numpy as np
import zenoh

from bus import codec
from bus.admission import Admission, decode_or_reason
from bus.impairment.layer import ImpairmentLayer
from bus.impairment.receiver import LinkReceiver

LIVENESS_POLL_S = 0.05
"""How often a round's wait looks again at which peers are alive."""


class Slot(NamedTuple):
    """Where the inbox keeps a message: its kind, tick, round (0 outside the policy's rounds) and sender."""

    kind: str
    tick: int
    round: int
    sender: int

    @classmethod
    def world_tick(cls, tick: int) -> "Slot":
        return cls("tick", tick, 0, codec.WORLD_SENDER)

    @classmethod
    def command(cls, tick: int, robot: int) -> "Slot":
        return cls("command", tick, 0, robot)

    @classmethod
    def policy_round(cls, tick: int, round_index: int, sender: int) -> "Slot":
        return cls("round", tick, round_index, sender)


def slot_of(message: codec.Message) -> Slot:
    if isinstance(message, codec.WorldTick):
        return Slot.world_tick(message.tick)
    if isinstance(message, codec.Command):
        return Slot.command(message.tick, message.robot)
    if isinstance(message, codec.RoundMessage):
        return Slot.policy_round(message.tick, message.round, message.sender)
    if isinstance(message, codec.Report):
        return Slot("report", message.tick, 0, message.sender)
    return Slot("links", message.tick, 0, codec.WORLD_SENDER)


class Inbox:
    def __init__(self, session: zenoh.Session, key_expressions: Iterable[str], run: str,
                 on_message: Callable[[codec.Message], None] | None = None, receiver: int | None = None,
                 admission: Admission | None = None, current_tick: Callable[[], int] | None = None, keep: bool = True):
        """``receiver``: the robot this inbox belongs to; round messages then keep (and check the values of)
        only the entries addressed to it or to everyone (``codec.decode``). ``current_tick()``: the tick the
        owner is at, the centre of the admission's windows."""
        self.expected_run = codec.run_id(run)
        self.receiver = receiver
        self.on_message = on_message
        self.admission, self.current_tick, self.keep = admission, current_tick, keep
        self.drops: Counter[str] = Counter()
        self.received = 0
        self._messages: dict[Slot, codec.Message] = {}
        self._digests: dict[Slot, int] = {}
        """The bytes' hash of every slot filled and not yet forgotten (taken ones too): repeats and conflicts."""
        self._changed = threading.Condition()
        self._condition_waiters = 0
        self._awaited: set[Slot] = set()
        """The slots a ``wait_for_all`` still waits for; it is woken only when the last one arrives."""
        self._subscribers = [session.declare_subscriber(key, self._on_sample) for key in key_expressions]

    def _judge(self, key: str, payload: bytes) -> tuple[codec.Message | None, str | None]:
        if self.admission is not None:
            tick = self.current_tick() if self.current_tick is not None else None
            return self.admission.judge(key, payload, tick, receiver=self.receiver)
        return decode_or_reason(payload, self.expected_run, self.receiver)

    def _drop(self, reason: str) -> None:
        with self._changed:
            self.drops[reason] += 1
            if self._condition_waiters:
                self._changed.notify_all()

    def _on_sample(self, sample: zenoh.Sample) -> None:
        payload = sample.payload.to_bytes()
        message, reason = self._judge(str(sample.key_expr), payload)
        if reason is not None:
            self._drop(reason)
            return
        slot = slot_of(message)
        digest = hash(payload)
        with self._changed:  # one acquisition per sample: the callback runs under the lock (it only sets fields)
            seen = self._digests.get(slot)
            if seen is not None:
                self.drops["duplicate" if seen == digest else "conflicting"] += 1
                return
            if self.on_message is not None:
                self.on_message(message)
            if not self.keep:
                return
            self._digests[slot] = digest
            self._messages[slot] = message
            self.received += 1
            completes = slot in self._awaited
            self._awaited.discard(slot)
            if self._condition_waiters or (completes and not self._awaited):
                self._changed.notify_all()

    def get(self, slot: Slot) -> codec.Message | None:
        with self._changed:
            return self._messages.get(slot)

    def take(self, slot: Slot) -> codec.Message | None:
        with self._changed:
            return self._messages.pop(slot, None)

    def wait_for(self, condition: Callable[[dict[Slot, codec.Message]], bool], timeout_s: float) -> bool:
        """Block until ``condition(messages)`` holds (True) or ``timeout_s`` passes (False)."""
        with self._changed:
            self._condition_waiters += 1
            try:
                return self._wait_locked(lambda: condition(self._messages), timeout_s)
            finally:
                self._condition_waiters -= 1

    def wait_for_all(self, slots: Iterable[Slot], timeout_s: float) -> bool:
        """Block until a message is in every one of ``slots`` (True) or ``timeout_s`` passes (False).

        Unlike ``wait_for`` the waiter is woken once, by the last awaited message, not by every sample:
        with 16 agents this saves 15 wake-ups per agent and round. One thread waits at a time.
        """
        with self._changed:
            self._awaited = {slot for slot in slots if slot not in self._messages}
            try:
                return self._wait_locked(lambda: not self._awaited, timeout_s)
            finally:
                self._awaited = set()

    def _wait_locked(self, done: Callable[[], bool], timeout_s: float) -> bool:
        """With the lock held: wait on it until ``done()`` (True) or ``timeout_s`` passes (False)."""
        deadline = time.monotonic() + timeout_s
        while not done():
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            self._changed.wait(left)
        return True

    def collect_round(self, tick: int, round_index: int, peers: Iterable[int], failed_now: Callable[[], np.ndarray],
                      deadline_s: float) -> dict[int, np.ndarray | None]:
        """Every peer's payload for this inbox's robot in a round (None: nothing came), after waiting until every
        peer still alive (``failed_now()`` (n,) bool, polled) has published it or ``deadline_s`` passes.

        Round 2 is addressed: a peer whose message holds no entry for this robot does not count it among its
        neighbours and is left out. Taken messages leave the inbox."""
        peers = [int(j) for j in peers]
        deadline = time.monotonic() + deadline_s
        while True:  # a peer that dies meanwhile is not waited for
            failed = failed_now()
            waiting = [Slot.policy_round(tick, round_index, j) for j in peers if not failed[j]]
            if self.wait_for_all(waiting, timeout_s=min(LIVENESS_POLL_S, max(0.0, deadline - time.monotonic()))):
                break
            if time.monotonic() >= deadline:
                break
        key = self.receiver if round_index == 2 else codec.EVERYONE
        offered: dict[int, np.ndarray | None] = {}
        for j in peers:
            message = self.take(Slot.policy_round(tick, round_index, j))
            if message is None:
                offered[j] = None
            elif key in message.entries:
                offered[j] = message.entries[key]
        return offered

    def forget_before(self, tick: int) -> None:
        with self._changed:
            for slot in [s for s in self._messages if s[1] < tick]:
                del self._messages[slot]
            for slot in [s for s in self._digests if s[1] < tick]:
                del self._digests[slot]

    @property
    def kept(self) -> int:
        """How many slots the inbox holds (messages and the record of taken ones): bounded by the windows."""
        with self._changed:
            return len(self._messages) + len(self._digests)

    def close(self) -> None:
        for subscriber in self._subscribers:
            subscriber.undeclare()
        self._subscribers = []


class BusLinkReceiver(LinkReceiver):
    """A robot's receiving end of its links over the bus: wait for the live peers, then decide, keep and count."""

    def __init__(self, layer: ImpairmentLayer, receiver: int, inbox: Inbox, failed_now: Callable[[], np.ndarray],
                 round_deadline_s: float):
        super().__init__(layer, receiver, deadline_ms=1000 * round_deadline_s)
        self.inbox, self.failed_now, self.round_deadline_s = inbox, failed_now, round_deadline_s

    def receive_round(self, tick: int, round_index: int, peers: Iterable[int], positions_m: np.ndarray) -> dict[int, np.ndarray]:
        """What the robot uses of its peers' messages of a round (``LinkReceiver.receive`` of what came)."""
        offered = self.inbox.collect_round(tick, round_index, peers, self.failed_now, self.round_deadline_s)
        return self.receive(tick, round_index, offered, positions_m)

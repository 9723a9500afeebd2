"""The receiving end of the bus: decode every sample, keep what is valid, count what is dropped.

An Inbox subscribes to key expressions of one run. Each sample is decoded with the run's id; a
sample that does not decode (garbage, another run, another version) is dropped and counted by
reason, never raised. Valid messages are kept by (kind, tick, round, sender) until taken, and
``wait_for`` blocks until a condition on them holds or a deadline passes.
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable

import zenoh

from bus import codec

Slot = tuple[str, int, int, int]
"""(kind name, tick, round, sender)."""


def slot_of(message: codec.Message) -> Slot:
    if isinstance(message, codec.WorldTick):
        return ("tick", message.tick, 0, codec.WORLD_SENDER)
    if isinstance(message, codec.Command):
        return ("command", message.tick, 0, message.robot)
    if isinstance(message, codec.RoundMessage):
        return ("round", message.tick, message.round, message.sender)
    if isinstance(message, codec.Report):
        return ("report", message.tick, 0, message.sender)
    return ("links", message.tick, 0, codec.WORLD_SENDER)


class Inbox:
    def __init__(self, session: zenoh.Session, key_expressions: Iterable[str], run: str,
                 on_message: Callable[[codec.Message], None] | None = None):
        self.expected_run = codec.run_id(run)
        self.on_message = on_message
        self.drops: Counter[str] = Counter()
        self.received = 0
        self._messages: dict[Slot, codec.Message] = {}
        self._changed = threading.Condition()
        self._subscribers = [session.declare_subscriber(key, self._on_sample) for key in key_expressions]

    def _on_sample(self, sample: zenoh.Sample) -> None:
        try:
            message = codec.decode(sample.payload.to_bytes(), expected_run=self.expected_run)
        except codec.CodecError as error:
            reason = "foreign_run" if "another run" in str(error) else "undecodable"
            with self._changed:
                self.drops[reason] += 1
                self._changed.notify_all()
            return
        if self.on_message is not None:
            self.on_message(message)
        with self._changed:
            self._messages[slot_of(message)] = message
            self.received += 1
            self._changed.notify_all()

    def get(self, slot: Slot) -> codec.Message | None:
        with self._changed:
            return self._messages.get(slot)

    def take(self, slot: Slot) -> codec.Message | None:
        with self._changed:
            return self._messages.pop(slot, None)

    def wait_for(self, condition: Callable[[dict[Slot, codec.Message]], bool], timeout_s: float) -> bool:
        """Block until ``condition(messages)`` holds (True) or ``timeout_s`` passes (False)."""
        deadline = time.monotonic() + timeout_s
        with self._changed:
            while not condition(self._messages):
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._changed.wait(left)
            return True

    def forget_before(self, tick: int) -> None:
        with self._changed:
            for slot in [s for s in self._messages if s[1] < tick]:
                del self._messages[slot]

    def close(self) -> None:
        for subscriber in self._subscribers:
            subscriber.undeclare()
        self._subscribers = []

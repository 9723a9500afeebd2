"""What the recorder admits into a run's record: what the run's receivers would admit, once per slot.

The recorder is the run's record (DESIGN.md, "The recording is the run's record"), so a sample becomes part
of it only when a live receiver would have kept it: bus/admission.py judges it by its key's role (key,
size, decoding, sender, team size, plausibility) with a window of ticks around the newest world tick
admitted, and bus/inbox.py's slots keep one message per (kind, tick, round, sender). A link report is on its
robot's own key and holds only the decisions of that robot's receiving end, each (round, sender) once, so it
is one slot per (tick, robot): a repeat is a ``duplicate`` (same bytes) or ``conflicting``.

A refused sample is counted by reason, and at most QUARANTINE_BYTES_PER_SENDER of them per sender (the
key's robot, the world or any unknown key) are kept for inspection in the recording's
quarantine channels, which replay never reads. So whatever a member sends, the record grows only with
what the run admits, and its quarantine by a bounded amount.

Judging is cheap for what is refused first (an unknown key or an oversized sample is refused before it
is decoded), which is what lets the recorder keep up with a flood: it runs where the sample arrives.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

from bus import codec
from bus.admission import KINDS, Admission
from bus.inbox import Slot, slot_of
from bus.signing import unsigned_part

TICKS_BEHIND = 300
"""A message of a tick this far behind the newest world tick is still admitted (a lagging agent's, 10 s at 0.033 s)."""
TICKS_AHEAD = 100
"""...and this far ahead (agents keep world ticks up to this far ahead of their own: agents/agent.py)."""
QUARANTINE_BYTES_PER_SENDER = 256 * 1024
"""Refused samples kept per sender, at most, in bytes; beyond, they are only counted."""
UNKNOWN_SENDER = "unknown"


@dataclass(frozen=True)
class Verdict:
    message: codec.Message | None
    """The admitted message; None when refused."""
    reason: str | None
    """Why it was refused (bus/admission.py's reasons, ``duplicate``, ``conflicting``); None when admitted."""
    quarantined: bool = False
    """Refused and kept in the quarantine channels."""
    mirrored: bool = False
    """A ROS 2 robot's traffic mirrored by the ROS 2 driver (bus/ros2_messages.py): recorded as it is, not judged."""
    payload: bytes | None = None
    """What is recorded of an admitted sample: its bytes, less the signature once verified (a signed run)."""


MIRRORED = Verdict(None, None, mirrored=True)


class RecordAdmission:
    """Judges each sample of a run for its record; keeps the slots of the window (bounded) and the quarantine budget."""

    def __init__(self, run: str, robots: int | None, tick_s: float | None):
        window = (TICKS_BEHIND, TICKS_AHEAD)
        self.admission = Admission(run, robots, tick_s=tick_s, windows={kind: window for kind in KINDS})
        self.newest_tick: int | None = None
        """The newest world tick admitted, the centre of the window; None before the first (then no window)."""
        self.refused: Counter[str] = Counter()
        self.quarantine_bytes: Counter[str] = Counter()
        self._slots: dict[Slot, int] = {}
        """Digest of the bytes admitted for each slot within the window."""
        self._forgotten_below: int | None = None

    def judge(self, key: str, payload: bytes) -> Verdict:
        message, reason = self.admission.judge(key, payload, current_tick=self.newest_tick)
        if reason is None:
            slot = slot_of(message)
            digest = hash(payload)
            if isinstance(message, codec.LinkReport):  # one report per robot and tick, on the robot's own key
                slot = slot._replace(sender=self.admission.role(key).sender)
            seen = self._slots.get(slot)
            if seen is not None:
                reason = "duplicate" if seen == digest else "conflicting"
            else:
                self._slots[slot] = digest
                if isinstance(message, codec.WorldTick) and (self.newest_tick is None or message.tick > self.newest_tick):
                    self.newest_tick = message.tick
                    self._forget_old_slots()
                signed = self.admission.verifier is not None
                return Verdict(message, None, payload=unsigned_part(payload) if signed else payload)
        self.refused[reason] += 1
        role = self.admission.role(key)  # only for what is refused or a link report: not on every admitted sample
        sender = UNKNOWN_SENDER if role is None else role.member  # whose quarantine budget it spends
        if self.quarantine_bytes[sender] + len(payload) > QUARANTINE_BYTES_PER_SENDER:
            return Verdict(None, reason)
        self.quarantine_bytes[sender] += len(payload)
        return Verdict(None, reason, quarantined=True)

    def _forget_old_slots(self) -> None:
        """Slots behind the window can no longer be filled (the window refuses them): drop them, now and then."""
        oldest = self.newest_tick - TICKS_BEHIND
        if self._forgotten_below is not None and oldest - self._forgotten_below < TICKS_BEHIND:
            return
        self._slots = {slot: digest for slot, digest in self._slots.items() if slot.tick >= oldest}
        self._forgotten_below = oldest

"""What a receiver admits from the bus: the key decides who sent a sample, the run decides how big it may be.

Every sample of a run is judged before it is kept, in this order, and a refused one is counted under
its reason (``Admission.judge``):

1. ``unknown_key``: the key is none of the run's (bus/keys.py), or names a robot the run does not have.
2. ``oversized``: more bytes than its kind can have in this run (``max_bytes``: a tick holds exactly
   the run's robots, a command two floats, a round message one entry per robot and the broadcast, a
   link report three rounds for every pair, a report at most REPORT_BYTES).
3. ``undecodable`` / ``foreign_run``: not a well-formed message of this run (bus/codec.py, checksum
   included).
4. ``spoofed``: the message is not what its key carries: another kind, or a sender or round other than
   the key's. A world tick or report comes only from the world's keys, a command only from its robot's
   key, a round message only from its sender's key of that round.
5. ``wrong_robot_count``: a tick that does not list exactly the run's robots; ``unknown_robot``: a link
   decision naming a robot the run does not have.
6. ``implausible``: a tick whose time is not its index times the tick (a bit-flipped index), or whose
   poses, velocities or goals are beyond PLAUSIBLE_M of the arena.
7. ``outside_window``: a tick index outside the receiver's window around its current tick (``windows``:
   per kind, ticks behind and ahead), so that what is kept is bounded whatever arrives.

Then the inbox keeps at most one message per slot: a repeat of the same bytes is a ``duplicate``, a
different message for a slot already filled or taken is ``conflicting``; the first is kept.

What this cannot do: a process on the run's router that publishes, on a robot's own key, a well-formed
message for a slot before that robot does is taken for it. Telling them apart needs authenticated
publishers (the bus's access control), not parsing.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from bus import codec
from bus.keys import RunKeys
from bus.signing import SIGNATURE_BYTES, Verifier

REPORT_BYTES = 256 * 1024
ROUND_FLOATS_PER_ENTRY = 512
"""The largest payload one round entry may carry (the policy's layouts need far fewer)."""
PLAUSIBLE_M = 1000.0
OVERHEAD_BYTES = codec.HEADER.size + codec.CHECKSUM.size
KINDS = ("tick", "report", "round", "command", "links")


def decode_or_reason(payload: bytes, expected_run: int, receiver: int | None = None) -> tuple[codec.Message | None, str | None]:
    """(the message, None), or (None, "foreign_run" or "undecodable")."""
    try:
        return codec.decode(payload, expected_run=expected_run, receiver=receiver), None
    except codec.CodecError as error:
        return None, "foreign_run" if "another run" in str(error) else "undecodable"


@dataclass(frozen=True)
class KeyRole:
    kind: str
    sender: int
    """A robot index, or codec.WORLD_SENDER."""
    round: int = 0

    @property
    def member(self) -> str:
        """The run member the key belongs to: "world" or "robot<i>" (bus/access.py)."""
        return "world" if self.sender == codec.WORLD_SENDER else f"robot{self.sender}"


@dataclass
class Admission:
    run: str
    robots: int | None
    """The run's team size; None: any up to codec.MAX_ROBOTS, and a tick's robot count is not checked."""
    tick_s: float | None = None
    """The world's tick (s): a tick's time must be its index times this. None: not checked."""
    windows: dict[str, tuple[int, int]] = field(default_factory=dict)
    """Per kind, (ticks behind, ticks ahead) of the current tick that are admitted; a kind not named: any tick."""
    verifier: Verifier | None = field(default_factory=Verifier.from_environment)
    """The members' public keys of a signed run (bus/signing.py): a sample must carry the signature of the member its
    key names (``unsigned`` otherwise). Default: the process's environment's; None: the run is not signed."""

    def __post_init__(self) -> None:
        self.keys = RunKeys(self.run)
        self.expected_run = codec.run_id(self.run)
        self._robot_key = re.compile(rf"^{re.escape(self.keys.prefix)}/robot/(\d+)/(r[123]|cmd|links)$")
        unknown = set(self.windows) - set(KINDS)
        if unknown:
            raise ValueError(f"windows: unknown kinds {sorted(unknown)} (kinds: {', '.join(KINDS)})")

    def role(self, key: str) -> KeyRole | None:
        """What a sample on ``key`` may be, from the key alone."""
        if key == self.keys.world_tick:
            return KeyRole("tick", codec.WORLD_SENDER)
        if key == self.keys.world_report:
            return KeyRole("report", codec.WORLD_SENDER)
        match = self._robot_key.match(key)
        if match is None or int(match.group(1)) >= self._bound:
            return None
        robot, what = int(match.group(1)), match.group(2)
        if what == "links":
            return KeyRole("links", robot)
        return KeyRole("command", robot) if what == "cmd" else KeyRole("round", robot, int(what[1]))

    @property
    def _bound(self) -> int:
        return codec.MAX_ROBOTS if self.robots is None else self.robots

    def max_bytes(self, kind: str) -> int:
        n = self._bound
        body = {"tick": 8 + n * codec.TICK_ROBOT.itemsize, "command": 16,
                "round": (n + 1) * (4 + 8 * ROUND_FLOATS_PER_ENTRY),
                "links": 3 * n * n * codec.LINK_DECISION.itemsize, "report": REPORT_BYTES}[kind]
        return OVERHEAD_BYTES + body

    def judge(self, key: str, payload: bytes, current_tick: int | None = None,
              receiver: int | None = None) -> tuple[codec.Message | None, str | None]:
        """(the message, None) when admitted, else (None or the message, the reason it is refused)."""
        role = self.role(key)
        if role is None:
            return None, "unknown_key"
        if len(payload) > self.max_bytes(role.kind) + (0 if self.verifier is None else SIGNATURE_BYTES):
            return None, "oversized"
        if self.verifier is not None:
            payload = self.verifier.verify(role.member, payload)
            if payload is None:
                return None, "unsigned"
        message, reason = decode_or_reason(payload, self.expected_run, receiver)
        if message is None:
            return None, reason
        reason = self._mismatch(role, message)
        if reason is None and current_tick is not None and role.kind in self.windows:
            behind, ahead = self.windows[role.kind]
            if not current_tick - behind <= message.tick <= current_tick + ahead:
                reason = "outside_window"
        return message, reason

    def _mismatch(self, role: KeyRole, message: codec.Message) -> str | None:
        expected = {"tick": codec.WorldTick, "report": codec.Report, "round": codec.RoundMessage,
                    "command": codec.Command, "links": codec.LinkReport}[role.kind]
        if not isinstance(message, expected):
            return "spoofed"
        if isinstance(message, codec.WorldTick):
            if self.robots is not None and len(message.poses) != self.robots:
                return "wrong_robot_count"
            if self.tick_s is not None and abs(message.time_s - message.tick * self.tick_s) > 1e-6 * max(1.0, message.time_s):
                return "implausible"
            if max(abs(message.poses[:, :2]).max(initial=0), abs(message.goals).max(initial=0),
                   abs(message.velocities).max(initial=0)) > PLAUSIBLE_M:
                return "implausible"
        elif isinstance(message, codec.Report):
            return None if message.sender == role.sender else "spoofed"
        elif isinstance(message, codec.RoundMessage):
            if message.sender != role.sender or message.round != role.round:
                return "spoofed"
        elif isinstance(message, codec.Command):
            return None if message.robot == role.sender else "spoofed"
        elif isinstance(message, codec.LinkReport):  # robot i reports the links into its own receiving end, each once
            decisions = message.decisions
            if len(decisions) and decisions["sender"].max() >= self._bound:
                return "unknown_robot"
            if (decisions["receiver"] != role.sender).any() or (decisions["sender"] == role.sender).any():
                return "spoofed"
            links = decisions[["round", "sender"]]
            if len(np.unique(links)) != len(links):
                return "conflicting"
        return None

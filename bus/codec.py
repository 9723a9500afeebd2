"""Compact binary messages of the bus, with strict validation.

Every message starts with a 24-byte little-endian header and ends with the CRC-32 (zlib's, u32) of
everything before it, so that a corrupted or mutated sample is refused rather than read as another
valid message (integrity against corruption, not authentication):

    magic "PHB" | version u8 | kind u8 | round u8 | sender u16 | run id u64 | tick u32 | count u16 | reserved u16

``sender`` is a robot index, or WORLD_SENDER for the world. The run id is the first 8 bytes of
BLAKE2b of the run name (``run_id``), so a receiver drops messages of other runs. Bodies, by kind
(floats are float64, all finite):

- TICK (world): time_s, then for ``count`` robots: pose (x, y, theta), velocity (v, w), goal (x, y),
  alive (u8 0/1).
- COMMAND (robot -> world): v (m/s), w (rad/s).
- ROUND (robot, round 1/2/3): ``count`` entries of receiver u16 (EVERYONE for a broadcast), n u16,
  n floats. Round 1 carries x^i, round 2 one entry per neighbour j {dH^i/dx^j, Z^R_ij, Z^J_ij},
  round 3 dH/dx^i (the layouts are the policy's, see controllers/three_rounds.py).
- LINKS (impairment reports): ``count`` decisions of sender u16, receiver u16, round u8, fate u8
  (FATES), delay u16 (the ticks the message of this tick is delayed by), age u16 (how many ticks before
  this one the message the receiver used was sent: 0 for a fresh one).
- REPORT (world or launcher): a JSON object in UTF-8 (accounting, final reports).

``decode`` raises :class:`CodecError`, and only that, for anything that is not a well-formed message
(wrong magic, version, kind, lengths, non-finite floats, duplicate receivers, another run).
"""

from __future__ import annotations

import hashlib
import json
import struct
import zlib
from dataclasses import dataclass

import numpy as np

MAGIC = b"PHB"
VERSION = 3
HEADER = struct.Struct("<3sBBBHQIHH")
CHECKSUM = struct.Struct("<I")
_ENTRY_HEADER = struct.Struct("<HH")
WORLD_SENDER = 0xFFFF
EVERYONE = 0xFFFF
MAX_ROBOTS = 1024
MAX_FLOATS = 4096

KIND_TICK, KIND_COMMAND, KIND_ROUND, KIND_LINKS, KIND_REPORT = 1, 2, 3, 4, 5
MAX_REPORT_BYTES = 1 << 20
FATES = {0: "delivered", 1: "dropped", 2: "disturbed", 3: "delayed", 4: "delayed_disturbed", 5: "out_of_range", 6: "stale"}
FATE_CODES = {name: code for code, name in FATES.items()}
LINK_DECISION = np.dtype([("sender", "<u2"), ("receiver", "<u2"), ("round", "u1"), ("fate", "u1"), ("delay", "<u2"),
                          ("age", "<u2")])
TICK_ROBOT = np.dtype([("pose", "<f8", (3,)), ("velocity", "<f8", (2,)), ("goal", "<f8", (2,)), ("alive", "u1")])


class CodecError(ValueError):
    """A byte string is not a well-formed message of this bus (or not of this run)."""


def run_id(run: str) -> int:
    return int.from_bytes(hashlib.blake2b(run.encode(), digest_size=8).digest(), "little")


@dataclass
class WorldTick:
    run_id: int
    tick: int
    time_s: float
    poses: np.ndarray  # (n, 3): x (m), y (m), theta (rad)
    velocities: np.ndarray  # (n, 2): v (m/s), w (rad/s)
    goals: np.ndarray  # (n, 2) m
    alive: np.ndarray  # (n,) bool


@dataclass
class Command:
    run_id: int
    tick: int
    robot: int
    v_m_s: float
    w_rad_s: float


@dataclass
class RoundMessage:
    run_id: int
    tick: int
    round: int
    sender: int
    entries: dict[int, np.ndarray]
    """receiver (EVERYONE for a broadcast) -> float64 payload."""


@dataclass
class LinkReport:
    run_id: int
    tick: int
    decisions: np.ndarray  # LINK_DECISION records


@dataclass
class Report:
    run_id: int
    tick: int
    sender: int
    content: dict


Message = WorldTick | Command | RoundMessage | LinkReport | Report


def is_the_worlds_final_report(message: Message | None) -> bool:
    """Whether ``message`` is the report the world sends last (world/server.py): from the world, ``final`` true, and
    naming its own tick as the run's ticks. One test for every member that ends on it (agents, the recorder, replay)."""
    if not (isinstance(message, Report) and message.sender == WORLD_SENDER and message.content.get("final") is True):
        return False
    ticks = message.content.get("ticks")
    return isinstance(ticks, int) and not isinstance(ticks, bool) and ticks == message.tick


def _header(kind: int, round_index: int, sender: int, run: int, tick: int, count: int) -> bytes:
    return HEADER.pack(MAGIC, VERSION, kind, round_index, sender, run, tick, count, 0)


def _finite(values: np.ndarray, what: str) -> np.ndarray:
    values = np.ascontiguousarray(values, dtype="<f8")
    if not np.isfinite(values).all():
        raise CodecError(f"{what}: non-finite values")
    return values


def encode(message: Message) -> bytes:
    """Bytes of a message, checksum included; refuses (CodecError) what ``decode`` would refuse."""
    return seal(_encode_unsealed(message))


def seal(unsealed: bytes) -> bytes:
    """``unsealed`` (a header and a body) with its checksum appended."""
    return bytes(unsealed) + CHECKSUM.pack(zlib.crc32(unsealed))


def unseal(data: bytes) -> bytes:
    """A message's bytes without their checksum (to build malformed messages in tests, then ``seal`` them)."""
    return bytes(data)[:-CHECKSUM.size]


def _encode_unsealed(message: Message) -> bytes:
    if isinstance(message, WorldTick):
        n = len(message.alive)
        if not 0 <= n <= MAX_ROBOTS:
            raise CodecError(f"tick: {n} robots, at most {MAX_ROBOTS}")
        body = np.zeros(n, dtype=TICK_ROBOT)
        body["pose"] = _finite(np.reshape(message.poses, (n, 3)), "tick poses")
        body["velocity"] = _finite(np.reshape(message.velocities, (n, 2)), "tick velocities")
        body["goal"] = _finite(np.reshape(message.goals, (n, 2)), "tick goals")
        body["alive"] = np.asarray(message.alive, dtype=bool)
        return (_header(KIND_TICK, 0, WORLD_SENDER, message.run_id, message.tick, n)
                + _finite(np.array([message.time_s]), "tick time").tobytes() + body.tobytes())
    if isinstance(message, Command):
        values = _finite(np.array([message.v_m_s, message.w_rad_s]), "command")
        return _header(KIND_COMMAND, 0, message.robot, message.run_id, message.tick, 1) + values.tobytes()
    if isinstance(message, RoundMessage):
        if message.round not in (1, 2, 3):
            raise CodecError(f"round: {message.round} is not 1, 2 or 3")
        parts = []
        for receiver, payload in message.entries.items():
            payload = _finite(np.ravel(payload), f"round {message.round} payload")
            if payload.size > MAX_FLOATS:
                raise CodecError(f"round payload of {payload.size} floats, at most {MAX_FLOATS}")
            parts.append(struct.pack("<HH", receiver, payload.size) + payload.tobytes())
        return _header(KIND_ROUND, message.round, message.sender, message.run_id, message.tick,
                       len(message.entries)) + b"".join(parts)
    if isinstance(message, LinkReport):
        decisions = np.ascontiguousarray(message.decisions, dtype=LINK_DECISION)
        return _header(KIND_LINKS, 0, WORLD_SENDER, message.run_id, message.tick, len(decisions)) + decisions.tobytes()
    if isinstance(message, Report):
        body = json.dumps(message.content, allow_nan=False).encode()
        if len(body) > MAX_REPORT_BYTES:
            raise CodecError(f"report of {len(body)} bytes, at most {MAX_REPORT_BYTES}")
        return _header(KIND_REPORT, 0, message.sender, message.run_id, message.tick, 1) + body
    raise CodecError(f"cannot encode {type(message).__name__}")


def decode(data: bytes, expected_run: int | None = None, receiver: int | None = None) -> Message:
    """The message in ``data``; CodecError for anything else (see the module docstring).

    ``receiver``: of a round message keep only the entries addressed to this robot or to EVERYONE.
    The whole message is still checked for its structure (lengths, receivers, trailing bytes), but
    only the kept payloads are read and checked for finite values: a receiver validates what it
    reads. An agent hearing 15 neighbours decodes a round-2 message in a fraction of the time.
    """
    data = bytes(data)
    if len(data) < HEADER.size + CHECKSUM.size:
        raise CodecError(f"{len(data)} bytes is shorter than the {HEADER.size}-byte header and the checksum")
    magic, version, kind, round_index, sender, run, tick, count, _ = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise CodecError("not a phmarl bus message (magic)")
    if version != VERSION:
        raise CodecError(f"version {version}, this code reads {VERSION}")
    (checksum,) = CHECKSUM.unpack_from(data, len(data) - CHECKSUM.size)
    if zlib.crc32(memoryview(data)[:-CHECKSUM.size]) != checksum:
        raise CodecError("checksum mismatch (corrupted)")
    if expected_run is not None and run != expected_run:
        raise CodecError("message of another run")
    body = memoryview(data)[HEADER.size:len(data) - CHECKSUM.size]
    if kind == KIND_TICK:
        expected = 8 + count * TICK_ROBOT.itemsize
        _length(body, expected, "tick")
        if sender != WORLD_SENDER or round_index != 0:
            raise CodecError("tick: sender must be the world and round 0")
        time_s = float(np.frombuffer(body[:8], dtype="<f8")[0])
        robots = np.frombuffer(body[8:], dtype=TICK_ROBOT, count=count)
        if not np.isfinite(time_s) or not all(np.isfinite(robots[f]).all() for f in ("pose", "velocity", "goal")):
            raise CodecError("tick: non-finite values")
        if (robots["alive"] > 1).any():
            raise CodecError("tick: alive flags must be 0 or 1")
        return WorldTick(run_id=run, tick=tick, time_s=time_s, poses=robots["pose"].copy(),
                         velocities=robots["velocity"].copy(), goals=robots["goal"].copy(), alive=robots["alive"] == 1)
    if kind == KIND_COMMAND:
        _length(body, 16, "command")
        if count != 1 or round_index != 0 or sender >= MAX_ROBOTS:
            raise CodecError("command: malformed header")
        v, w = np.frombuffer(body, dtype="<f8")
        if not (np.isfinite(v) and np.isfinite(w)):
            raise CodecError("command: non-finite values")
        return Command(run_id=run, tick=tick, robot=sender, v_m_s=float(v), w_rad_s=float(w))
    if kind == KIND_ROUND:
        if round_index not in (1, 2, 3) or sender >= MAX_ROBOTS:
            raise CodecError(f"round message: round {round_index}, sender {sender}")
        entries, seen, offset = {}, set(), 0
        for _ in range(count):
            if len(body) - offset < 4:
                raise CodecError("round message: truncated entry header")
            addressee, size = _ENTRY_HEADER.unpack_from(body, offset)
            offset += 4
            if size > MAX_FLOATS or len(body) - offset < 8 * size:
                raise CodecError("round message: truncated payload")
            if addressee in seen or (addressee != EVERYONE and addressee >= MAX_ROBOTS):
                raise CodecError(f"round message: bad or repeated receiver {addressee}")
            seen.add(addressee)
            if receiver is None or addressee == receiver or addressee == EVERYONE:
                payload = np.frombuffer(body, dtype="<f8", count=size, offset=offset).copy()
                if not np.isfinite(payload).all():
                    raise CodecError("round message: non-finite values")
                entries[addressee] = payload
            offset += 8 * size
        if offset != len(body):
            raise CodecError(f"round message: {len(body) - offset} trailing bytes")
        return RoundMessage(run_id=run, tick=tick, round=round_index, sender=sender, entries=entries)
    if kind == KIND_LINKS:
        _length(body, count * LINK_DECISION.itemsize, "link report")
        decisions = np.frombuffer(body, dtype=LINK_DECISION, count=count).copy()
        if not np.isin(decisions["fate"], list(FATES)).all() or not np.isin(decisions["round"], (1, 2, 3)).all():
            raise CodecError("link report: unknown fate or round")
        return LinkReport(run_id=run, tick=tick, decisions=decisions)
    if kind == KIND_REPORT:
        if count != 1 or round_index != 0 or len(body) > MAX_REPORT_BYTES:
            raise CodecError("report: malformed header or too long")
        try:
            content = json.loads(bytes(body).decode("utf-8"), parse_constant=_refuse_constant)
        except (UnicodeDecodeError, ValueError, RecursionError) as error:
            raise CodecError(f"report: not a JSON object: {error}") from None
        if not isinstance(content, dict):
            raise CodecError("report: not a JSON object")
        return Report(run_id=run, tick=tick, sender=sender, content=content)
    raise CodecError(f"unknown message kind {kind}")


def _refuse_constant(name: str):
    raise ValueError(f"{name} is not allowed")


def _length(body: memoryview, expected: int, what: str) -> None:
    if len(body) != expected:
        raise CodecError(f"{what}: body of {len(body)} bytes, expected {expected}")

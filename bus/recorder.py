"""The recorder: a process that writes every sample of a run's keys to an MCAP file.

    python -m bus.recorder --run RUN --connect tcp/127.0.0.1:7447 --out run.mcap [--seconds S]

Channels: one per Zenoh key with the samples as they travelled (message encoding
``phmarl-bus-v1``, the bytes of :mod:`bus.codec`: what ``phmarl replay`` reads back exactly); beside
them every message decoded, as JSON with a JSON Schema (:mod:`bus.decoded`: ticks, per-robot poses,
commands, the three rounds' messages, link decisions, reports), which any MCAP reader and Foxglove's
Plot panel read; and the scene channels Foxglove's 3D panel opens, ``/scene/robots`` and
``/scene/links``, ``foxglove.SceneUpdate`` in protobuf with Foxglove's own schema (:mod:`bus.foxglove`).

Log times are simulated time: a message about tick k is logged at k x ``tick_s`` from the run's start,
so Foxglove plays a run at its real speed; publish times are the wall clock at receipt. A sample that
does not decode, or names a tick far from the newest one, is logged at the newest tick's time.

Chunks are zstd-compressed and small (32 KiB), and the writer flushes at least once a second, so a
recorder killed with SIGKILL leaves a file whose chunks up to the last second are readable
(:func:`bus.recording.read_recording` recovers them). SIGINT/SIGTERM finish the file with its index,
after writing what is still queued (for at most DRAIN_S; the rest is counted as ``unwritten``). A recorder that
its launcher stops (``--owner-ends-the-run``) first goes on receiving until the launcher's end-of-run sample
(``phmarl/<run>/owner/end``, put once every other member has stopped) has come, for at most DRAIN_S: on a busy
machine the last ticks may still be on their way through the bus when the signal comes. The file is finished
before the recorder makes any further call into the bus (a call there that never returns cannot cost the file), and
a recorder not done DRAIN_S + 5 s after the signal writes every thread's stack to its log.

Only what the run's receivers would admit is recorded (bus/record_admission.py), and it is judged as it
arrives, on the bus's thread: a refused sample (oversized, spoofed, outside the tick window, a repeat...)
never waits in the queue. It is counted in ``not_decoded`` by reason, and a bounded sample of them per
sender goes to the quarantine channels ``/quarantine/<key>`` (encoding ``phmarl-quarantine-v1``, the bytes
as they came), which replay does not read. At most QUEUE_BYTES wait to be written; a flood beyond is
dropped and counted (``overflow``). The counts are the recorder's last line of output (the launcher
reads them from its log).
"""

from __future__ import annotations

import argparse
import faulthandler
import json
import os
import signal
import sys
import threading
import time
from collections import Counter, deque
from pathlib import Path

import zenoh
from mcap.writer import CompressionType, Writer

from bus import codec
from bus.decoded import SCHEMAS, decoded_messages
from bus.foxglove import SCENE_ENCODING, SCENE_SCHEMA_NAME, file_descriptor_set, links_scene, robots_scene
from bus.keys import RunKeys
from bus.liveliness import WorldPresence
from bus.record_admission import MIRRORED, RecordAdmission, Verdict
from bus.results import publish_result
from bus.ros2_messages import parse_mirror_key, schema_text
from bus.session import ENDPOINT_HELP, client_config, member_endpoint, open_session

RAW_ENCODING = "phmarl-bus-v1"
QUARANTINE_ENCODING = "phmarl-quarantine-v1"
QUARANTINE_TOPIC = "/quarantine/"
CHUNK_BYTES = 32 * 1024
FLUSH_EVERY_S = 1.0
TICK_WINDOW = 10_000
"""A message naming a tick further than this from the newest tick seen is logged at the newest tick's time."""


class McapRecording:
    """Writes samples (key, bytes, receive time) into an MCAP file, with the decoded scene channels."""

    def __init__(self, path: Path, run: str, tick_s: float, compression: CompressionType = CompressionType.ZSTD,
                 robots: int | None = None):
        self.file = open(path, "wb")
        self.writer = Writer(self.file, chunk_size=CHUNK_BYTES, compression=compression)
        self.writer.start(profile="", library="phmarl-testbed")
        self.writer.add_metadata("run", {"run": run, "run_id": str(codec.run_id(run)), "tick_s": repr(tick_s)})
        self.run, self.expected_run, self.tick_s = run, codec.run_id(run), tick_s
        self.ros2_samples = 0
        self.channels: dict[str, int] = {}
        scene = self.writer.register_schema(SCENE_SCHEMA_NAME, SCENE_ENCODING, file_descriptor_set())
        self.robots_channel = self.writer.register_channel("/scene/robots", SCENE_ENCODING, scene)
        self.links_channel = self.writer.register_channel("/scene/links", SCENE_ENCODING, scene)
        self.schemas: dict[str, int] = {}
        self.last_positions = None
        self.newest_tick = 0
        self.samples = self.quarantined = 0
        self.admission = RecordAdmission(run, robots, tick_s)
        self.last_flush = time.monotonic()

    @property
    def not_decoded(self) -> Counter[str]:
        """Samples not recorded, by the reason they were refused (oversized, spoofed, outside_window, duplicate, ...)."""
        return self.admission.refused

    def _log_time_ns(self, tick: int | None) -> int:
        """Simulated time of ``tick`` (None or far from the newest tick: the newest tick's)."""
        if tick is not None and abs(tick - self.newest_tick) <= TICK_WINDOW:
            self.newest_tick = max(self.newest_tick, tick)
        else:
            tick = self.newest_tick
        return int(round(tick * self.tick_s * 1e9))

    def _channel(self, topic: str, encoding: str, schema_name: str | None = None) -> int:
        channel = self.channels.get(topic)
        if channel is None:
            schema = 0
            if schema_name is not None:
                if schema_name not in self.schemas:
                    self.schemas[schema_name] = self.writer.register_schema(
                        schema_name, "jsonschema", json.dumps(SCHEMAS[schema_name]).encode())
                schema = self.schemas[schema_name]
            channel = self.channels[topic] = self.writer.register_channel(topic, encoding, schema)
        return channel

    def _ros2_channel(self, topic: str, type_name: str) -> int:
        """A channel of ROS 2 traffic: ``cdr`` messages with the type's ``ros2msg`` schema (bus/ros2_messages.py)."""
        channel = self.channels.get(topic)
        if channel is None:
            if type_name not in self.schemas:
                self.schemas[type_name] = self.writer.register_schema(type_name, "ros2msg", schema_text(type_name).encode())
            channel = self.channels[topic] = self.writer.register_channel(topic, "cdr", self.schemas[type_name])
        return channel

    def judge(self, key: str, payload: bytes) -> Verdict:
        """What becomes of a sample of ``key``: a ROS 2 robot's mirrored traffic is recorded as it is (MIRRORED), the
        rest as bus/record_admission.py says. Callable from the bus's thread while another thread writes."""
        if parse_mirror_key(self.run, key) is not None:
            return MIRRORED
        return self.admission.judge(key, payload)

    def write(self, key: str, payload: bytes, time_ns: int, verdict: Verdict | None = None) -> None:
        """One sample of ``key`` received at wall time ``time_ns``, with its ``judge`` verdict (judged here if None)."""
        if verdict is None:
            verdict = self.judge(key, payload)
        if verdict.mirrored:  # a ROS 2 robot's traffic, as the ROS 2 driver sent and received it
            ros2 = parse_mirror_key(self.run, key)
            self.writer.add_message(self._ros2_channel(*ros2), log_time=self._log_time_ns(None), data=payload,
                                    publish_time=time_ns, sequence=self.ros2_samples)
            self.ros2_samples += 1
            return
        message = verdict.message
        if message is None:
            if verdict.quarantined:
                self.writer.add_message(self._channel(QUARANTINE_TOPIC + key, QUARANTINE_ENCODING),
                                        log_time=self._log_time_ns(None), data=payload, publish_time=time_ns,
                                        sequence=self.quarantined)
                self.quarantined += 1
            return
        log_time = self._log_time_ns(getattr(message, "tick", None))
        self.writer.add_message(self._channel(key, RAW_ENCODING), log_time=log_time,
                                data=payload if verdict.payload is None else verdict.payload, publish_time=time_ns,
                                sequence=self.samples)
        self.samples += 1
        for topic, schema_name, content in decoded_messages(message, self.tick_s):
            self.writer.add_message(self._channel(topic, "json", schema_name), log_time=log_time, publish_time=time_ns,
                                    data=json.dumps(content).encode())
        if isinstance(message, codec.WorldTick):
            self.last_positions = message.poses[:, :2]
            self.writer.add_message(self.robots_channel, log_time=log_time, publish_time=time_ns,
                                    data=robots_scene(log_time, message.poses, message.goals, message.alive))
        elif isinstance(message, codec.LinkReport) and self.last_positions is not None:
            self.writer.add_message(self.links_channel, log_time=log_time, publish_time=time_ns,
                                    data=links_scene(log_time, self.last_positions, message.decisions, codec.FATES))
        if time.monotonic() - self.last_flush >= FLUSH_EVERY_S:
            self.flush()

    def flush(self) -> None:
        self.writer.flush()
        self.last_flush = time.monotonic()

    def close(self) -> None:
        self.writer.finish()
        self.file.close()


def _quietly(undeclare) -> None:
    """Undeclare on a session whose router may be gone (the launcher died): an error here must not lose the file."""
    try:
        undeclare()
    except Exception:  # noqa: BLE001 - zenoh's errors of a closed transport
        pass


QUEUE_BYTES = 64 * 1024 * 1024
"""Bytes of samples waiting to be written at most; beyond, a sample is dropped and counted (``overflow``)."""
DRAIN_S = 20.0
"""After SIGINT/SIGTERM, what is queued is written for at most this long, then the file is finished."""


class WriteQueue:
    """Samples with their verdicts, from the bus's thread to the writer, bounded in bytes.

    It waits on a ``threading.Condition``, never on ``queue.SimpleQueue.get(timeout=...)``: in CPython before 3.13 that
    call blocks for good once a signal handler has run past its timeout (it recomputes a negative timeout, which means
    "forever"), so a recorder whose SIGTERM came while its queue was empty went deaf and was killed with its file
    unfinished (tests/test_recorder.py holds the wait against such a signal)."""

    def __init__(self, max_bytes: int):
        self.items: deque[tuple[tuple, int]] = deque()
        self.max_bytes, self.bytes, self.overflow = max_bytes, 0, 0
        self.ready = threading.Condition()

    def put(self, item: tuple, size: int) -> None:
        with self.ready:
            if self.bytes + size > self.max_bytes:
                self.overflow += 1
                return
            self.bytes += size
            self.items.append((item, size))
            self.ready.notify()

    def get(self, timeout_s: float) -> tuple | None:
        """The oldest sample, waiting at most ``timeout_s`` for one (a signal handler may run meanwhile); None if none."""
        with self.ready:
            if not self.items and timeout_s > 0:
                self.ready.wait(timeout_s)
            if not self.items:
                return None
            item, size = self.items.popleft()
            self.bytes -= size
            return item

    def __len__(self) -> int:
        with self.ready:
            return len(self.items)


def end_the_recording(session: zenoh.Session, run: str) -> None:
    """The run's owner, once every other member has stopped: the end-of-run sample that a recorder started with
    ``owner_ends_the_run`` waits for, behind everything the members sent."""
    session.put(RunKeys(run).owner_end, b"end", congestion_control=zenoh.CongestionControl.BLOCK)


def record(run: str, endpoint: str, out: Path, seconds: float | None = None, ready_file: Path | None = None,
           tick_s: float = 0.033, robots: int | None = None, until_world_ends: bool = False,
           owner_ends_the_run: bool = False) -> dict:
    """Record until ``seconds`` pass or SIGINT/SIGTERM; returns counts. ``tick_s``: the world's tick (s).
    ``until_world_ends``: also stop once the world's liveliness token, seen, is gone (a recorder on a host of
    its own, which no launcher stops), and the world's final report is here (at most DRAIN_S after: a killed world
    sends none). ``owner_ends_the_run``: after SIGINT/SIGTERM, go on receiving until the
    owner's end-of-run sample (RunKeys.owner_end) is here, for at most DRAIN_S. The counts also go to the run's
    owner (bus/results.py)."""
    keys = RunKeys(run)
    inbox = WriteQueue(QUEUE_BYTES)
    stop = {"now": False, "signalled_at": None}
    accepting = {"open": True, "late": 0}  # plain values: set from the main thread, read on the bus's
    end_of_run = threading.Event()
    world_finished = threading.Event()  # the world's final report is in the queue

    def on_signal(signum, frame):
        if not stop["now"]:
            print(f"recorder: signal {signum}, finishing the file", file=sys.stderr, flush=True)
            faulthandler.dump_traceback_later(DRAIN_S + 5.0)  # a file not finished by then: where each thread is
            stop["signalled_at"] = time.monotonic()
        stop["now"] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    recording = McapRecording(out, run, tick_s, robots=robots)

    def enqueue(sample) -> None:  # on the bus's thread: judged here, so that what is refused never waits
        key = str(sample.key_expr)
        if key == keys.owner_end:
            end_of_run.set()
            return
        if not accepting["open"]:  # the last drain has begun: what comes now is not written
            accepting["late"] += 1
            return
        payload = sample.payload.to_bytes()
        verdict = recording.judge(key, payload)
        if verdict.mirrored or verdict.message is not None or verdict.quarantined:
            inbox.put((key, payload, time.time_ns(), verdict), len(payload))
            if codec.is_the_worlds_final_report(verdict.message):
                world_finished.set()

    started = time.monotonic()
    parent = os.getppid()
    with open_session(client_config(endpoint)) as session:
        subscriber = session.declare_subscriber(keys.everything, enqueue)
        token = session.liveliness().declare_token(keys.liveliness("recorder"))
        world = WorldPresence(session, keys)
        if ready_file is not None:
            ready_file.write_text("ready\n")
        try:
            while not stop["now"] and (seconds is None or time.monotonic() - started < seconds):
                if os.getppid() != parent:  # the launcher is gone: finish the file (it sends no signal when killed)
                    print("recorder: the launcher is gone, finishing the file", file=sys.stderr, flush=True)
                    break
                if until_world_ends and world.gone:  # its token can overtake its last samples: wait for its final report
                    if not world_finished.wait(DRAIN_S):
                        print(f"recorder: the world is gone without its final report within {DRAIN_S:g} s",
                              file=sys.stderr, flush=True)
                    break
                item = inbox.get(timeout_s=0.1)
                if item is None:
                    if time.monotonic() - recording.last_flush >= FLUSH_EVERY_S:
                        recording.flush()
                    continue
                recording.write(*item)
            draining_until = time.monotonic() + DRAIN_S
            if stop["now"] and owner_ends_the_run:  # what the members sent last is still on its way
                while not end_of_run.is_set() and time.monotonic() < draining_until:
                    item = inbox.get(timeout_s=0.1)
                    if item is not None:
                        recording.write(*item)
                if not end_of_run.is_set():
                    print(f"recorder: no end-of-run sample from the owner within {DRAIN_S:g} s", file=sys.stderr,
                          flush=True)
            accepting["open"] = False  # no bus call here: the queue stops growing, and the file is finished next
            while len(inbox) and time.monotonic() < draining_until:
                item = inbox.get(timeout_s=0.0)
                if item is not None:
                    recording.write(*item)
            unwritten = len(inbox)
        finally:
            recording.close()  # first: whatever the bus does now (its router may be gone), the file is finished
            finished_s = None if stop["signalled_at"] is None else round(time.monotonic() - stop["signalled_at"], 3)
            print(f"recorder: file finished{'' if finished_s is None else f' {finished_s:g} s after the signal'}",
                  file=sys.stderr, flush=True)
            _quietly(subscriber.undeclare)
            _quietly(world.close)
            _quietly(token.undeclare)
        counts = {"samples": recording.samples, "ros2_samples": recording.ros2_samples,
                  "not_decoded": dict(recording.not_decoded), "quarantined": recording.quarantined,
                  "overflow": inbox.overflow, "unwritten": unwritten, "after_the_end": accepting["late"],
                  "end_of_run_heard": end_of_run.is_set(), "world_final_report_heard": world_finished.is_set(),
                  "finished_s_after_signal": finished_s, "file": str(Path(out).resolve())}
        _quietly(lambda: publish_result(session, run, "recorder", json.dumps(counts).encode()))
    faulthandler.cancel_dump_traceback_later()
    return counts


def main(argv: list[str] | None = None) -> int:
    faulthandler.enable()  # a crash inside the bus's native code still leaves its trace in the log
    parser = argparse.ArgumentParser(prog="python -m bus.recorder", description=__doc__.splitlines()[0])
    parser.add_argument("--run", required=True)
    parser.add_argument("--connect", default=None, help=ENDPOINT_HELP)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--seconds", type=float, default=None)
    parser.add_argument("--ready-file", type=Path, default=None, help="written once the subscription is live")
    parser.add_argument("--tick-s", type=float, default=0.033, help="the world's tick in s: log times are tick x this")
    parser.add_argument("--robots", type=int, default=None, help="the run's team size (bounds what is decoded)")
    parser.add_argument("--until-world-ends", action="store_true",
                        help="stop once the world has come and gone (a recorder that no launcher stops)")
    parser.add_argument("--owner-ends-the-run", action="store_true",
                        help="after SIGTERM, record until the launcher's end-of-run sample is here (at most "
                             f"{DRAIN_S:g} s)")
    args = parser.parse_args(argv)
    counts = record(args.run, member_endpoint(args.connect), args.out, args.seconds, args.ready_file, args.tick_s,
                    args.robots, args.until_world_ends, args.owner_ends_the_run)
    print(json.dumps(counts))
    return 0


if __name__ == "__main__":
    sys.exit(main())

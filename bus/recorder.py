"""The recorder: a process that writes every sample of a run's keys to an MCAP file.

    python -m bus.recorder --run RUN --connect tcp/127.0.0.1:7447 --out run.mcap [--seconds S]

Channels: one per Zenoh key with the samples as they travelled (message encoding
``phmarl-bus-v1``, the bytes of :mod:`bus.codec`), plus decoded channels Foxglove opens:
``/scene/robots`` (robot poses and goals) and ``/scene/links`` (links coloured by their fate), both
foxglove.SceneUpdate in JSON. Chunks are small (32 KiB) and the writer flushes at least once a
second, so a recorder killed with SIGKILL leaves a file whose chunks up to the last second are
readable (:func:`bus.recording.read_recording` recovers them). SIGINT/SIGTERM finish the file with
its index. Undecodable samples are recorded raw and counted, never fatal.
"""

from __future__ import annotations

import argparse
import json
import queue
import signal
import sys
import time
from pathlib import Path

from mcap.writer import CompressionType, Writer

from bus import codec
from bus.foxglove import SCENE_SCHEMA, SCENE_SCHEMA_NAME, links_scene, robots_scene
from bus.keys import RunKeys
from bus.session import client_config, open_session

RAW_ENCODING = "phmarl-bus-v1"
CHUNK_BYTES = 32 * 1024
FLUSH_EVERY_S = 1.0


class McapRecording:
    """Writes samples (key, bytes, receive time) into an MCAP file, with the decoded scene channels."""

    def __init__(self, path: Path, run: str):
        self.file = open(path, "wb")
        self.writer = Writer(self.file, chunk_size=CHUNK_BYTES, compression=CompressionType.NONE)
        self.writer.start(profile="", library="phmarl-testbed")
        self.writer.add_metadata("run", {"run": run, "run_id": str(codec.run_id(run))})
        self.expected_run = codec.run_id(run)
        self.channels: dict[str, int] = {}
        schema = self.writer.register_schema(SCENE_SCHEMA_NAME, "jsonschema", json.dumps(SCENE_SCHEMA).encode())
        self.robots_channel = self.writer.register_channel("/scene/robots", "json", schema)
        self.links_channel = self.writer.register_channel("/scene/links", "json", schema)
        self.last_positions = None
        self.samples = self.undecodable = 0
        self.last_flush = time.monotonic()

    def write(self, key: str, payload: bytes, time_ns: int) -> None:
        channel = self.channels.get(key)
        if channel is None:
            channel = self.channels[key] = self.writer.register_channel(key, RAW_ENCODING, 0)
        self.writer.add_message(channel, log_time=time_ns, data=payload, publish_time=time_ns, sequence=self.samples)
        self.samples += 1
        try:
            message = codec.decode(payload, expected_run=self.expected_run)
        except codec.CodecError:
            self.undecodable += 1
            message = None
        if isinstance(message, codec.WorldTick):
            self.last_positions = message.poses[:, :2]
            self.writer.add_message(self.robots_channel, log_time=time_ns, publish_time=time_ns,
                                    data=robots_scene(time_ns, message.poses, message.goals, message.alive))
        elif isinstance(message, codec.LinkReport) and self.last_positions is not None:
            self.writer.add_message(self.links_channel, log_time=time_ns, publish_time=time_ns,
                                    data=links_scene(time_ns, self.last_positions, message.decisions, codec.FATES))
        if time.monotonic() - self.last_flush >= FLUSH_EVERY_S:
            self.flush()

    def flush(self) -> None:
        self.writer.flush()
        self.last_flush = time.monotonic()

    def close(self) -> None:
        self.writer.finish()
        self.file.close()


def record(run: str, endpoint: str, out: Path, seconds: float | None = None, ready_file: Path | None = None) -> dict:
    """Record until ``seconds`` pass or SIGINT/SIGTERM; returns counts."""
    keys = RunKeys(run)
    inbox: queue.Queue = queue.Queue()
    stop = {"now": False}

    def on_signal(signum, frame):
        stop["now"] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    recording = McapRecording(out, run)
    started = time.monotonic()
    with open_session(client_config(endpoint)) as session:
        subscriber = session.declare_subscriber(
            keys.everything, lambda sample: inbox.put((str(sample.key_expr), sample.payload.to_bytes(), time.time_ns())))
        token = session.liveliness().declare_token(keys.liveliness("recorder"))
        if ready_file is not None:
            ready_file.write_text("ready\n")
        try:
            while not stop["now"] and (seconds is None or time.monotonic() - started < seconds):
                try:
                    key, payload, time_ns = inbox.get(timeout=0.1)
                except queue.Empty:
                    if time.monotonic() - recording.last_flush >= FLUSH_EVERY_S:
                        recording.flush()
                    continue
                recording.write(key, payload, time_ns)
            subscriber.undeclare()
            while not inbox.empty():
                recording.write(*inbox.get_nowait())
        finally:
            token.undeclare()
            recording.close()
    return {"samples": recording.samples, "undecodable": recording.undecodable}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bus.recorder", description=__doc__.splitlines()[0])
    parser.add_argument("--run", required=True)
    parser.add_argument("--connect", required=True, help="endpoint of the run's router, e.g. tcp/127.0.0.1:7447")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--seconds", type=float, default=None)
    parser.add_argument("--ready-file", type=Path, default=None, help="written once the subscription is live")
    args = parser.parse_args(argv)
    counts = record(args.run, args.connect, args.out, args.seconds, args.ready_file)
    print(json.dumps(counts))
    return 0


if __name__ == "__main__":
    sys.exit(main())

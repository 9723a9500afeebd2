"""The MCAP recorder as a real process: what it writes, and what survives SIGKILL."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from mcap.reader import make_reader

from bus import codec
from bus.keys import RunKeys
from bus.recorder import DRAIN_S, end_the_recording
from bus.recording import read_recording
from bus.session import declare_publisher

ROOT = Path(__file__).resolve().parents[1]
RUN = "recorded"


def tick_message(tick: int) -> bytes:
    poses = np.array([[0.01 * tick, 0.0, 0.0], [-0.5, 0.2, 1.0]])
    return codec.encode(codec.WorldTick(codec.run_id(RUN), tick, 0.033 * tick, poses, np.zeros((2, 2)),
                                        np.array([[1.0, 0.0], [0.0, 1.0]]), np.array([True, True])))


def start_recorder(endpoint: str, out: Path, *flags: str) -> subprocess.Popen:
    ready = out.with_suffix(".ready")
    process = subprocess.Popen([sys.executable, "-m", "bus.recorder", "--run", RUN, "--connect", endpoint,
                                "--out", str(out), "--ready-file", str(ready), *flags], cwd=ROOT,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 20
    while not ready.exists():
        if process.poll() is not None or time.monotonic() > deadline:
            raise AssertionError(f"recorder did not start: {process.communicate()}")
        time.sleep(0.02)
    return process


def publish_ticks(session, seconds: float, rate_hz: float | None = 200.0) -> list[tuple[int, float]]:
    """World ticks (and every tenth tick a link report) for ``seconds``, at ``rate_hz`` or (None) as fast as they go."""
    publisher = declare_publisher(session, RunKeys(RUN).world_tick)
    links = declare_publisher(session, RunKeys(RUN).robot_links(0))
    deadline = time.monotonic() + 10
    while not (publisher.matching_status.matching and links.matching_status.matching) and time.monotonic() < deadline:
        time.sleep(0.01)  # the recorder's subscription has reached the router
    sent, tick, started = [], 0, time.monotonic()
    while time.monotonic() - started < seconds:
        publisher.put(tick_message(tick))
        if tick % 10 == 0:
            links.put(codec.encode(codec.LinkReport(codec.run_id(RUN), tick, np.array(
                [(1, 0, 1, 0, 0, 0), (1, 0, 2, 1, 0, 0)], dtype=codec.LINK_DECISION))))
        sent.append((tick, time.monotonic()))
        tick += 1
        if rate_hz is not None:
            time.sleep(1 / rate_hz)
    return sent


def test_recorder_killed_with_sigkill_leaves_every_chunk_but_the_last_second(router, tmp_path):
    endpoint, session = router
    out = tmp_path / "run.mcap"
    recorder = start_recorder(endpoint, out)
    sent = publish_ticks(session, seconds=2.5)
    killed_at = time.monotonic()
    recorder.send_signal(signal.SIGKILL)
    recorder.wait(timeout=10)
    recording = read_recording(out)
    ticks = recording.ticks(codec.run_id(RUN))["tick"]
    older_than_a_second = [tick for tick, at in sent if at < killed_at - 1.2]
    assert len(ticks) >= len(older_than_a_second)
    assert ticks.tolist() == list(range(len(ticks)))  # in order, none missing before the cut


def test_a_recorder_stopped_by_its_owner_writes_every_sample_sent_before_the_end_of_run_into_an_indexed_file(
        router, tmp_path):
    """SIGTERM right after a burst, while samples are still on their way (what a busy machine makes of a run's last
    ticks), then the owner's end-of-run sample: every one is in the file, in order, and the file has its index."""
    endpoint, session = router
    out = tmp_path / "run.mcap"
    recorder = start_recorder(endpoint, out, "--owner-ends-the-run")
    sent = publish_ticks(session, seconds=0.5, rate_hz=None)
    recorder.send_signal(signal.SIGTERM)
    end_the_recording(session, RUN)
    _, stderr = recorder.communicate(timeout=DRAIN_S + 30)
    assert b"no end-of-run sample" not in stderr
    with out.open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and "/scene/robots" in {c.topic for c in summary.channels.values()}
    recording = read_recording(out)
    assert not recording.truncated
    assert recording.ticks()["tick"].tolist() == [tick for tick, _ in sent]
    decisions = recording.link_decisions()
    assert len(decisions) == 2 * len(range(0, len(sent), 10))
    assert recording.decoded_messages >= len(sent)


def test_a_recorder_whose_bus_teardown_never_returns_has_already_finished_its_file(router, tmp_path):
    """Every bus call after the last drain (undeclaring, leaving the session) made to hang: the file is finished with
    its index before the first of them, so a recorder its launcher must SIGKILL later loses nothing."""
    endpoint, session = router
    out, ready = tmp_path / "run.mcap", tmp_path / "run.ready"
    hanging = ("import sys, time, bus.recorder as r; r._quietly = lambda call: time.sleep(3600); "
               "sys.exit(r.main(sys.argv[1:]))")
    recorder = subprocess.Popen([sys.executable, "-c", hanging, "--run", RUN, "--connect", endpoint, "--out", str(out),
                                 "--ready-file", str(ready), "--owner-ends-the-run"], cwd=ROOT,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 20
        while not ready.exists() and recorder.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        sent = publish_ticks(session, seconds=0.3)
        recorder.send_signal(signal.SIGTERM)
        end_the_recording(session, RUN)
        deadline = time.monotonic() + DRAIN_S + 30
        while read_recording(out).truncated and time.monotonic() < deadline:
            time.sleep(0.1)
        recording = read_recording(out)
        assert recorder.poll() is None  # still inside the teardown that never returns
        assert not recording.truncated
        assert recording.ticks()["tick"].tolist() == [tick for tick, _ in sent]
    finally:
        recorder.kill()
        recorder.wait()


def test_a_recorder_on_a_host_of_its_own_waits_for_the_worlds_final_report_however_late_after_its_token(router, tmp_path):
    """The world's liveliness token can reach the recorder before its last samples: here the token goes 1.5 s before
    the world's last tick and final report are sent, and the recorder, which nobody stops, still writes both."""
    endpoint, session = router
    out = tmp_path / "run.mcap"
    keys = RunKeys(RUN)
    token = session.liveliness().declare_token(keys.liveliness("world"))
    recorder = start_recorder(endpoint, out, "--until-world-ends")
    sent = publish_ticks(session, seconds=0.3)
    token.undeclare()
    time.sleep(1.5)  # not a wait for anything: the token's end overtakes the last samples by this much
    last = len(sent)
    declare_publisher(session, keys.world_tick).put(tick_message(last))
    final = codec.Report(codec.run_id(RUN), last, codec.WORLD_SENDER, {"final": True, "ticks": last})
    declare_publisher(session, keys.world_report).put(codec.encode(final))
    _, stderr = recorder.communicate(timeout=DRAIN_S + 30)
    assert recorder.returncode == 0 and b"without its final report" not in stderr
    recording = read_recording(out)
    assert not recording.truncated
    assert recording.ticks()["tick"].tolist() == [*(tick for tick, _ in sent), last]


def test_a_recording_cut_short_says_why_its_reader_stopped(router, tmp_path):
    endpoint, session = router
    out = tmp_path / "run.mcap"
    recorder = start_recorder(endpoint, out)
    publish_ticks(session, seconds=1.5)
    recorder.send_signal(signal.SIGKILL)
    recorder.wait(timeout=10)
    cut = read_recording(out)
    whole = tmp_path / "whole.mcap"
    recorder = start_recorder(endpoint, whole)
    publish_ticks(session, seconds=0.5)
    recorder.send_signal(signal.SIGTERM)
    recorder.communicate(timeout=DRAIN_S + 30)
    finished = read_recording(whole)
    assert cut.truncated and cut.reader_error != ""
    assert not finished.truncated and finished.reader_error == ""


SIGNALLED_WAIT = """
import signal, sys, threading, time
from bus.recorder import WriteQueue
TIMEOUT_S, HANDLER_S = 0.2, 0.4
def handler(signum, frame):  # outlasts the wait's timeout, as a handler descheduled on a busy machine does
    end = time.monotonic() + HANDLER_S
    while time.monotonic() < end:
        pass
signal.signal(signal.SIGUSR1, handler)
main, go = threading.main_thread().ident, threading.Event()
def signaller():
    while True:
        go.wait()
        go.clear()
        time.sleep(TIMEOUT_S / 2)
        signal.pthread_kill(main, signal.SIGUSR1)
threading.Thread(target=signaller, daemon=True).start()
queue, signalled_waits = WriteQueue(1024), 0
for trial in range(20):
    go.set()
    started = time.monotonic()
    assert queue.get(TIMEOUT_S) is None
    signalled_waits += time.monotonic() - started >= HANDLER_S  # the handler ran inside the wait
    if signalled_waits:
        break
print(signalled_waits)
"""


def test_a_recorder_waiting_on_an_empty_queue_still_returns_when_a_signal_handler_outlasts_the_wait():
    """What left a recorder deaf to its SIGTERM at the end of a run (CPython's SimpleQueue.get before 3.13 then blocks
    for good): the wait ends, and the main loop can see the signal. A wait that never ends fails on the timeout."""
    done = subprocess.run([sys.executable, "-c", SIGNALLED_WAIT], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert int(done.stdout) >= 1, "no trial had the signal come during the wait"

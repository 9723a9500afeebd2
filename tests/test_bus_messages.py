"""Real Zenoh sessions between real processes: every message type round-trips; bad samples are counted."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from bus import codec
from bus.inbox import Inbox, slot_of
from bus.keys import RunKeys
from bus.session import BusConfig
from configuration import ConfigError
from tests.bus_peer import sample_messages

ROOT = Path(__file__).resolve().parents[1]


def run_peer(*arguments: str, timeout: float = 30) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tests.bus_peer", *arguments], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout, check=True)


def same(a: codec.Message, b: codec.Message) -> bool:
    if type(a) is not type(b):
        return False
    for name, value in vars(a).items():
        other = getattr(b, name)
        if isinstance(value, dict):
            if value.keys() != other.keys() or not all(np.array_equal(value[k], other[k]) for k in value):
                return False
        elif isinstance(value, np.ndarray):
            if not np.array_equal(value, other):
                return False
        elif value != other:
            return False
    return True


def test_every_message_type_round_trips_between_processes(router):
    endpoint, session = router
    run = "roundtrip"
    inbox = Inbox(session, [RunKeys(run).everything], run)
    run_peer("publish", endpoint, run)
    expected = sample_messages(run)
    assert inbox.wait_for(lambda messages: len(messages) >= len(expected), timeout_s=5)
    for _, message in expected:
        received = inbox.get(slot_of(message))
        assert received is not None and same(received, message), type(message).__name__
    inbox.close()


def test_garbage_and_foreign_messages_are_counted_and_dropped(router):
    endpoint, session = router
    run = "dropcount"
    inbox = Inbox(session, [RunKeys(run).everything], run)
    run_peer("publish", endpoint, run)
    count = len(sample_messages(run))
    assert inbox.wait_for(lambda messages: len(messages) >= count, timeout_s=5)
    assert inbox.drops == {"undecodable": 1, "foreign_run": 1}
    assert inbox.received == count
    inbox.close()


def test_another_run_on_the_same_router_is_not_heard(router):
    endpoint, session = router
    inbox = Inbox(session, [RunKeys("listener").everything], "listener")
    run_peer("publish", endpoint, "talker", "1.0")  # nobody subscribes to "talker": wait briefly
    time.sleep(0.3)
    assert inbox.received == 0 and sum(inbox.drops.values()) == 0
    inbox.close()


def test_default_session_listens_on_loopback_without_multicast():
    config = BusConfig()
    assert config.listen == ("tcp/127.0.0.1:0",) and config.multicast_scouting is False


def test_client_without_endpoint_is_a_config_error():
    from configuration import from_mapping

    with pytest.raises(ConfigError, match="connect"):
        from_mapping(BusConfig, {"mode": "client", "listen": []})


def test_codec_refuses_a_message_of_another_run():
    message = codec.Command(codec.run_id("a"), 1, 0, 0.1, 0.2)
    with pytest.raises(codec.CodecError, match="another run"):
        codec.decode(codec.encode(message), expected_run=codec.run_id("b"))


def test_codec_refuses_non_finite_payloads():
    with pytest.raises(codec.CodecError, match="non-finite"):
        codec.encode(codec.RoundMessage(1, 1, 1, 0, {codec.EVERYONE: np.array([np.nan])}))


@pytest.mark.parametrize("sender, content, tick, final", [
    (codec.WORLD_SENDER, {"final": True, "ticks": 43}, 43, True),
    (2, {"final": True, "ticks": 43}, 43, False),  # a robot's report ends nobody's run
    (codec.WORLD_SENDER, {"final": True, "ticks": 40}, 43, False),  # it names another tick than its own
    (codec.WORLD_SENDER, {"final": 1, "ticks": 43}, 43, False),
    (codec.WORLD_SENDER, {"final": True, "ticks": True}, 1, False),
    (codec.WORLD_SENDER, {"tick_counts": {}}, 43, False),  # a tick's report
])
def test_only_the_worlds_own_final_report_is_one(sender, content, tick, final):
    """What agents, the recorder and replay end on (codec.is_the_worlds_final_report), once its bytes have decoded."""
    message = codec.decode(codec.encode(codec.Report(codec.run_id("r"), tick, sender, content)))
    assert codec.is_the_worlds_final_report(message) is final


def round2_bytes(entries: dict[int, np.ndarray]) -> bytes:
    return codec.encode(codec.RoundMessage(1, 5, 2, 0, entries))


def test_a_receiver_decodes_only_its_own_and_broadcast_entries():
    data = round2_bytes({1: np.arange(3.0), 2: np.ones(2), codec.EVERYONE: np.zeros(1)})
    message = codec.decode(data, receiver=2)
    assert set(message.entries) == {2, codec.EVERYONE}
    np.testing.assert_array_equal(message.entries[2], np.ones(2))
    assert set(codec.decode(data).entries) == {1, 2, codec.EVERYONE}


def test_a_receiver_still_refuses_a_malformed_message_and_its_own_non_finite_entry():
    data = bytearray(codec.unseal(round2_bytes({1: np.arange(3.0), 2: np.ones(2)})))
    with pytest.raises(codec.CodecError, match="trailing"):
        codec.decode(codec.seal(bytes(data) + b"\0"), receiver=2)
    own_value_offset = codec.HEADER.size + 4 + 3 * 8 + 4  # past entry 1, past entry 2's header
    data[own_value_offset:own_value_offset + 8] = np.array([np.inf]).tobytes()
    with pytest.raises(codec.CodecError, match="non-finite"):
        codec.decode(codec.seal(data), receiver=2)
    assert set(codec.decode(codec.seal(data), receiver=1).entries) == {1}  # robot 1 does not read robot 2's values


def test_a_corrupted_byte_anywhere_is_refused_by_the_checksum():
    data = round2_bytes({1: np.arange(3.0), 2: np.ones(2)})
    for position in range(len(data)):
        for bit in range(8):
            corrupted = bytearray(data)
            corrupted[position] ^= 1 << bit
            with pytest.raises(codec.CodecError):
                codec.decode(bytes(corrupted))

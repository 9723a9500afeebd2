"""Property tests: the decoder raises nothing but CodecError, on random bytes and on mutated valid messages."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from bus import codec
from tests.bus_peer import sample_messages

VALID = [codec.encode(message) for _, message in sample_messages("fuzz")]


def decodes_or_refuses(data: bytes) -> None:
    for receiver in (None, 1):  # the whole message, and one robot's entries of it
        try:
            codec.decode(data, receiver=receiver)
        except codec.CodecError:
            pass


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=512))
def test_random_bytes_raise_only_codec_errors(data):
    decodes_or_refuses(data)


@settings(max_examples=400, deadline=None)
@given(st.sampled_from(VALID), st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 255)), max_size=8),
       st.integers(0, 600))
def test_mutated_messages_raise_only_codec_errors(message, flips, cut):
    data = bytearray(message)
    for position, value in flips:
        data[position % len(data)] = value
    decodes_or_refuses(bytes(data[: max(0, len(data) - cut % (len(data) + 1))]))


@given(st.sampled_from(VALID))
def test_valid_messages_decode_and_reencode_to_the_same_bytes(message):
    assert codec.encode(codec.decode(message)) == message


@settings(max_examples=400, deadline=None)
@given(st.sampled_from(VALID), st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 255)), max_size=8),
       st.integers(0, 600))
def test_mutated_messages_with_a_valid_checksum_raise_only_codec_errors(message, flips, cut):
    data = bytearray(codec.unseal(message))  # past the checksum: the structure's own checks
    for position, value in flips:
        data[position % len(data)] = value
    decodes_or_refuses(codec.seal(bytes(data[: max(0, len(data) - cut % (len(data) + 1))])))

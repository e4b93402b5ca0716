"""The stream decoder applies the OHC firmware's sliding-window rule."""

import contextlib

from hypothesis import given
from hypothesis import strategies as st

from ohc_protocol.decoder import StreamDecoder, decode_stream
from ohc_protocol.messages import Message, MessageType
from ohc_protocol.packets import PACKET_SIZE, ForwardMsg, Stop, decode_packet
from tests.ohc_protocol.strategies import packets


def firmware_rule(stream: bytes) -> list[bytes]:
    """The OHC's receive interrupt, byte by byte: a zeroed 132-byte ring buffer and a running
    XOR; after each byte, accept the window if its oldest byte is 0x55 and the XOR is 0."""
    ring = bytearray(PACKET_SIZE)
    head = 0
    checksum = 0
    accepted = []
    for byte in stream:
        checksum ^= ring[head]
        ring[head] = byte
        checksum ^= byte
        head = (head + 1) % PACKET_SIZE
        if ring[head] == 0x55 and checksum == 0:
            accepted.append(bytes(ring[head:] + ring[:head]))
    return accepted


def is_subsequence(needles, haystack) -> bool:
    it = iter(haystack)
    return all(any(needle == item for item in it) for needle in needles)


@given(st.lists(st.tuples(st.binary(max_size=300), packets), max_size=6), st.binary(max_size=200))
def test_finds_every_packet_with_garbage_between(chunks, tail):
    stream = b"".join(garbage + packet.encode() for garbage, packet in chunks) + tail
    found = decode_stream(stream)
    assert is_subsequence([packet for _, packet in chunks], found)


@given(st.binary(max_size=1500), st.lists(packets, max_size=3))
def test_equals_the_firmware_rule_byte_by_byte(noise, inserted):
    stream = (
        noise[: len(noise) // 2] + b"".join(p.encode() for p in inserted) + noise[len(noise) // 2 :]
    )
    expected = []
    for window in firmware_rule(stream):
        with contextlib.suppress(ValueError):
            expected.append(decode_packet(window))
    assert decode_stream(stream) == expected


@given(st.lists(packets, min_size=1, max_size=4), st.lists(st.integers(0, 700), max_size=8))
def test_chunked_feeding_equals_whole_stream(sent, cuts):
    stream = b"\x55\x13garbage" + b"".join(p.encode() for p in sent)
    points = sorted({min(c, len(stream)) for c in cuts})
    decoder = StreamDecoder()
    found = []
    for start, end in zip([0, *points], [*points, len(stream)], strict=True):
        found += decoder.feed(stream[start:end])
    assert found == decode_stream(stream)
    assert decoder.frames >= len(sent)


@given(packets, st.integers(0, PACKET_SIZE - 1), st.integers(1, 255))
def test_a_packet_with_any_flipped_byte_is_dropped(packet, index, flip):
    raw = bytearray(packet.encode())
    raw[index] ^= flip
    assert decode_stream(bytes(raw)) == []


def test_resynchronises_after_a_truncated_packet():
    run = ForwardMsg(Message.command(MessageType.RUN))
    stream = run.encode()[:70] + Stop().encode() + run.encode()
    assert decode_stream(stream) == [Stop(), run]


def test_unknown_type_is_counted_not_returned():
    body = b"\x55\x07" + bytes(129)
    decoder = StreamDecoder()
    assert decoder.feed(body + bytes([0x55 ^ 0x07])) == []
    assert (decoder.frames, decoder.unparsed) == (1, 1)

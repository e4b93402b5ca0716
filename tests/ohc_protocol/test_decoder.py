"""The stream decoder applies the OHC firmware's sliding-window rule."""

import contextlib

import numpy as np
from hypothesis import example, given
from hypothesis import strategies as st

from ohc_protocol.decoder import StreamDecoder, accepted_windows, decode_stream
from ohc_protocol.errors import PacketError
from ohc_protocol.messages import Message, MessageType
from ohc_protocol.packets import PACKET_SIZE, BootPage, ForwardMsg, Stop, decode_packet, frame
from tests.ohc_protocol.firmware_rule import firmware_rule
from tests.ohc_protocol.strategies import packets

SPEC_TYPES = range(7)  # STOP 0 .. FORWARDMSGSINGLE 6 (kilobot-facts.md)


def expected_counts(windows: list[bytes]) -> tuple[int, int, int]:
    """(frames, unknown, unparsed) for the windows the byte-by-byte rule accepted."""
    known = [window for window in windows if window[1] in SPEC_TYPES]
    unparsed = 0
    for window in known:
        try:
            decode_packet(window)
        except PacketError:
            unparsed += 1
    return len(windows), len(windows) - len(known), unparsed


def counts(decoder: StreamDecoder) -> tuple[int, int, int]:
    return decoder.frames, decoder.unknown, decoder.unparsed


def is_subsequence(needles, haystack) -> bool:
    it = iter(haystack)
    return all(any(needle == item for item in it) for needle in needles)


@given(st.lists(st.tuples(st.binary(max_size=300), packets), max_size=6), st.binary(max_size=200))
@example([(b"", Stop()), (b"", Stop())], b"")  # an extra window of type 0x55 between them
def test_finds_every_packet_with_garbage_between(chunks, tail):
    stream = b"".join(garbage + packet.encode() for garbage, packet in chunks) + tail
    found = decode_stream(stream)
    assert is_subsequence([packet for _, packet in chunks], found)


@given(st.binary(max_size=1500), st.lists(packets, max_size=3))
@example(b"", [Stop(), Stop()])  # the STOP checksum and the next STOP: a window of type 0x55
def test_equals_the_firmware_rule_byte_by_byte(noise, inserted):
    stream = (
        noise[: len(noise) // 2] + b"".join(p.encode() for p in inserted) + noise[len(noise) // 2 :]
    )
    windows = firmware_rule(stream)
    expected = []
    for window in windows:
        with contextlib.suppress(PacketError):
            expected.append(decode_packet(window))
    decoder = StreamDecoder()
    assert decoder.feed(stream) == expected
    assert counts(decoder) == expected_counts(windows)


@given(st.lists(packets, min_size=1, max_size=4), st.lists(st.integers(0, 700), max_size=8))
@example([Stop(), Stop()], [141, 272])  # cuts just inside and just after the window of type 0x55
def test_chunked_feeding_equals_whole_stream(sent, cuts):
    stream = b"\x55\x13garbage" + b"".join(p.encode() for p in sent)
    points = sorted({min(c, len(stream)) for c in cuts})
    decoder = StreamDecoder()
    found = []
    for start, end in zip([0, *points], [*points, len(stream)], strict=True):
        found += decoder.feed(stream[start:end])
    assert found == decode_stream(stream)
    # Every packet sent is a window the firmware accepts; the rest are windows it finds too.
    assert counts(decoder) == expected_counts(firmware_rule(stream))
    assert decoder.frames - decoder.unknown - decoder.unparsed >= len(sent)


def test_two_stops_back_to_back_make_three_windows_the_middle_of_unknown_type():
    stream = Stop().encode() * 2
    starts = accepted_windows(np.frombuffer(stream, dtype=np.uint8))
    assert starts.tolist() == [0, PACKET_SIZE - 1, PACKET_SIZE]
    middle = stream[PACKET_SIZE - 1 : 2 * PACKET_SIZE - 1]
    assert middle[:2] == b"\x55\x55" and firmware_rule(stream)[1] == middle
    decoder = StreamDecoder()
    assert decoder.feed(stream) == [Stop(), Stop()]
    assert counts(decoder) == (3, 1, 0)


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
    decoder = StreamDecoder()
    assert decoder.feed(frame(0x07)) == []
    assert counts(decoder) == (1, 1, 0)


def test_a_known_type_with_a_refused_field_is_counted_unparsed():
    decoder = StreamDecoder()
    assert decoder.feed(frame(BootPage.TYPE, bytes([230]) + bytes(128))) == []
    assert counts(decoder) == (1, 0, 1)

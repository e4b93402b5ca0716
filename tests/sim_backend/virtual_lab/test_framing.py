"""The OHC's sliding-window rule: spec vectors, resynchronisation, dropped bad packets."""

from functools import reduce

from hypothesis import example, given
from hypothesis import strategies as st

from sim_backend.virtual_lab.framing import SlidingWindow
from tests.ohc_protocol.firmware_rule import firmware_rule

from .wire import packet

RUN_FROM_SPEC = bytes([0x55, 0x02]) + bytes(9) + bytes([0x88]) + bytes(119) + bytes([0xDF])


def all_packets(stream: bytes, chunk: int | None = None) -> list[bytes]:
    """Every packet the window accepts in ``stream``, fed in chunks of ``chunk`` bytes."""
    window, found = SlidingWindow(), []
    pieces = (
        [stream] if chunk is None else [stream[i : i + chunk] for i in range(0, len(stream), chunk)]
    )
    for piece in pieces:
        while piece:
            used, pkt = window.next_packet(piece)
            piece = piece[used:]
            if pkt is not None:
                found.append(pkt)
    return found


def test_spec_run_vector_is_accepted():
    assert len(RUN_FROM_SPEC) == 132
    assert all_packets(RUN_FROM_SPEC) == [RUN_FROM_SPEC]


def test_spec_checksums_match_the_test_helper():
    zero = {0x83: 0xD4, 0x84: 0xD3, 0x85: 0xD2, 0x87: 0xD0, 0x80: 0xD7, 0x86: 0xD1, 0x88: 0xDF}
    for msg_type, checksum in zero.items():
        frame = bytes([0x55, 0x02]) + bytes(9) + bytes([msg_type]) + bytes(119) + bytes([checksum])
        assert all_packets(frame) == [frame]
    assert all_packets(bytes([0x55, 0x00]) + bytes(129) + b"\x55")[0][1] == 0  # STOP
    assert all_packets(bytes([0x55, 0x01]) + bytes(129) + b"\x54")[0][1] == 1  # LEDTOGGLE


def test_wrong_checksum_is_dropped():
    assert all_packets(RUN_FROM_SPEC[:-1] + b"\xde") == []


payloads = st.binary(min_size=0, max_size=129)
garbage = st.binary(min_size=0, max_size=300)


def test_two_stops_back_to_back_are_three_windows_the_middle_of_type_0x55():
    stop = packet(0)
    assert stop[-1] == 0x55  # a STOP's checksum is a header byte
    assert all_packets(stop + stop) == [stop, stop[-1:] + stop[:-1], stop]


@given(st.lists(st.tuples(garbage, st.integers(0, 255), payloads), min_size=1, max_size=5), garbage)
@example([(b"", 0, b""), (b"", 0, b"")], b"")  # two STOPs: a window of type 0x55 between them
def test_every_packet_is_found_through_garbage(items, tail):
    stream, sent = b"", []
    for junk, kind, payload in items:
        frame = packet(kind, payload)
        stream += junk + frame
        sent.append(frame)
    found = all_packets(stream + tail)
    # Exactly the windows the interrupt accepts byte by byte, the packets sent among them in
    # order; the others are windows that straddle packets or garbage.
    assert found == firmware_rule(stream + tail)
    for frame in found:
        assert frame[0] == 0x55 and reduce(lambda a, b: a ^ b, frame, 0) == 0
    it = iter(found)
    assert all(any(f == frame for f in it) for frame in sent)


@given(garbage, st.integers(0, 255), payloads, st.integers(1, 40))
def test_chunking_does_not_change_what_is_found(junk, kind, payload, chunk):
    stream = junk + packet(kind, payload) + junk
    assert all_packets(stream, chunk) == all_packets(stream)


@given(payloads, st.integers(0, 131), st.integers(1, 255))
def test_a_flipped_byte_drops_the_packet(payload, where, flip):
    frame = bytearray(packet(2, payload))
    frame[where] ^= flip
    assert bytes(frame) not in all_packets(bytes(132) + bytes(frame) + bytes(132))

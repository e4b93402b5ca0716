"""Packets, messages, calibration payloads and GPS frames: spec vectors, round trips, refusals."""

import pytest
from hypothesis import given

from ohc_protocol.calib import (
    CalibMode,
    CalibPayload,
    calib_save,
    calib_straight,
    calib_turn_left,
    calib_turn_right,
    calib_uid,
)
from ohc_protocol.errors import OHCError, PacketError
from ohc_protocol.gps import GpsEntry
from ohc_protocol.messages import Message, MessageType, boot_size_message, user_message
from ohc_protocol.packets import (
    PACKET_SIZE,
    BootPage,
    ForwardMsg,
    ForwardRawMsg,
    GpsFrame,
    LedToggle,
    Stop,
    decode_packet,
    xor_checksum,
)
from tests.ohc_protocol.strategies import messages, packets

# kilobot-facts.md: checksums of a FORWARDMSG with zero data.
ZERO_DATA_CHECKSUMS = {
    MessageType.RUN: 0xDF,
    MessageType.RESET: 0xD4,
    MessageType.SLEEP: 0xD3,
    MessageType.WAKEUP: 0xD2,
    MessageType.VOLTAGE: 0xD0,
    MessageType.BOOT: 0xD7,
    MessageType.CHARGE: 0xD1,
}


def test_run_packet_vector():
    raw = ForwardMsg(Message.command(MessageType.RUN)).encode()
    expected = bytes([0x55, 0x02]) + bytes(9) + bytes([0x88]) + bytes(119) + bytes([0xDF])
    assert raw == expected


@pytest.mark.parametrize(("msg_type", "checksum"), sorted(ZERO_DATA_CHECKSUMS.items()))
def test_command_checksum_vectors(msg_type, checksum):
    raw = ForwardMsg(Message.command(msg_type)).encode()
    assert len(raw) == PACKET_SIZE
    assert raw[:2] == b"\x55\x02" and raw[11] == msg_type
    assert raw[-1] == checksum


def test_stop_and_ledtoggle_vectors():
    assert Stop().encode() == b"\x55\x00" + bytes(129) + b"\x55"
    assert LedToggle().encode() == b"\x55\x01" + bytes(129) + b"\x54"


@given(packets)
def test_every_packet_round_trips(packet):
    raw = packet.encode()
    assert len(raw) == PACKET_SIZE and raw[0] == 0x55 and raw[1] == packet.TYPE
    assert xor_checksum(raw) == 0
    assert decode_packet(raw) == packet


@given(messages)
def test_message_bytes_round_trip_with_crc_low_byte_first(message):
    raw = message.to_bytes()
    assert raw[10] | raw[11] << 8 == message.crc
    assert Message.from_bytes(raw) == message


def test_message_crc_vector_on_the_wire():
    assert Message.command(MessageType.RUN).to_bytes()[-2:] == bytes([0xC7, 0x94])
    assert boot_size_message(0).crc == 0x3B9D


def test_message_with_wrong_crc_is_refused():
    raw = bytearray(Message.command(MessageType.RUN).to_bytes())
    raw[10] ^= 1
    with pytest.raises(PacketError, match="CRC mismatch"):
        Message.from_bytes(bytes(raw))


def test_raw_message_packet_carries_crc():
    packet = ForwardRawMsg.of(Message.command(MessageType.SLEEP))
    assert packet.encode()[2:14] == bytes(9) + bytes([0x84, 0xAB, 0x5E])


def test_boot_page_layout():
    data = bytes(range(128))
    raw = BootPage(7, data).encode()
    assert raw[1] == 4 and raw[2] == 7 and raw[3:131] == data


def test_gps_frame_layout_little_endian():
    frame = GpsFrame((GpsEntry(0x0102, -1, 2, -3), GpsEntry(5, 300, -300, 127)))
    raw = frame.encode()
    assert raw[2:10] == bytes([0x02, 0x01, 0xFF, 0xFF, 0x02, 0x00, 0xFD, 0x00])
    assert raw[10:18] == bytes([5, 0, 0x2C, 0x01, 0xD4, 0xFE, 0x7F, 0])
    assert raw[18:131] == bytes(113)


@pytest.mark.parametrize(
    ("payload", "data"),
    [
        (calib_uid(0x1234), [1, 0x34, 0x12, 0, 0, 0, 0, 0, 0]),
        (calib_turn_left(70), [2, 0, 0, 70, 0, 0, 0, 0, 0]),
        (calib_turn_right(65), [3, 0, 0, 0, 65, 0, 0, 0, 0]),
        (calib_straight(60, 62), [4, 0, 0, 0, 0, 60, 62, 0, 0]),
        (calib_save(), [0] * 9),
    ],
)
def test_calibration_payloads(payload, data):
    message = payload.to_message()
    assert message.type == MessageType.CALIB
    assert list(message.data) == data
    assert CalibPayload.from_message(message) == payload


def test_user_message_pads_and_checks_type():
    assert user_message(b"\x01\xff", 5) == Message(b"\x01\xff" + bytes(7), 5)
    with pytest.raises(PacketError, match="0..127"):
        user_message(b"", 0x88)
    with pytest.raises(PacketError, match="at most 9"):
        user_message(bytes(10))


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: BootPage(220, bytes(128)), "page number"),
        (lambda: BootPage(0, bytes(127)), "128 bytes"),
        (lambda: Message(bytes(8), 0), "9 data bytes"),
        (lambda: Message(bytes(9), 256), "one byte"),
        (lambda: ForwardMsg(b"not a message"), "expected a Message"),
        (lambda: ForwardRawMsg(bytes(11)), "12 bytes"),
        (lambda: GpsFrame(tuple(GpsEntry(1, 0, 0, 0) for _ in range(17))), "at most 16"),
        (lambda: GpsFrame((GpsEntry(1, 0, 0, 0), GpsEntry(0, 0, 0, 0))), "entry 1 is all zero"),
        (lambda: GpsEntry(1, 40000, 0, 0), "x must be"),
        (lambda: GpsEntry(1, 0, 0, 128), "theta must be"),
        (lambda: CalibPayload(CalibMode.UID, uid=70000), "uid is 0..65535"),
        (lambda: CalibPayload(9), "calibration mode"),
        (lambda: calib_turn_left(256), "turn_left must be one byte"),
        (lambda: boot_size_message(300), "page count"),
    ],
)
def test_bad_fields_are_refused_when_built(build, match):
    with pytest.raises(PacketError, match=match):
        build()


@pytest.mark.parametrize(
    ("raw", "match"),
    [
        (Stop().encode()[:-1], "132 bytes"),
        (b"\x54" + Stop().encode()[1:-1] + b"\x54", "starts with 0x55"),
        (Stop().encode()[:-1] + b"\x00", "checksum"),
        (b"\x55\x09" + bytes(129) + b"\x5c", "unknown packet type 9"),
    ],
)
def test_bad_frames_are_refused_when_parsed(raw, match):
    with pytest.raises(OHCError, match=match):
        decode_packet(raw)

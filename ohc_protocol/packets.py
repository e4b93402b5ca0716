"""PC -> OHC packets: 132 bytes each, 0x55, type, 129 payload bytes, XOR checksum.

Byte 0 is 0x55, byte 1 the packet type, bytes 2..130 the payload (unused bytes zero) and
byte 131 the XOR of bytes 0..130, so that all 132 bytes XOR to zero. Every packet is a frozen
dataclass validated when built: the OHC never replies, so it cannot reject a bad frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import ClassVar

import numpy as np

from ohc_protocol.errors import PacketError
from ohc_protocol.gps import GpsEntry, decode_entries, encode_entries
from ohc_protocol.messages import DATA_BYTES, MESSAGE_BYTES, Message

PACKET_SIZE = 132
HEADER = 0x55
PAYLOAD_BYTES = PACKET_SIZE - 3
PAGE_SIZE = 128
MAX_PAGES = 220
# One packet on the wire at 38400 8N1: 132 bytes x 10 bits (34.4 ms).
PACKET_WIRE_S = PACKET_SIZE * 10 / 38400


class PacketType(IntEnum):
    """Byte 1 of a packet."""

    STOP = 0
    LEDTOGGLE = 1
    FORWARDMSG = 2
    FORWARDRAWMSG = 3
    BOOTPAGE = 4
    GPSFRAME = 5
    FORWARDMSGSINGLE = 6


# Packet types the OHC keeps repeating over IR until the next packet arrives.
REPEATING_TYPES = frozenset({PacketType.FORWARDMSG, PacketType.FORWARDRAWMSG})


def xor_checksum(data: bytes) -> int:
    """The XOR of all bytes (0 for an empty string)."""
    return int(np.bitwise_xor.reduce(np.frombuffer(data, dtype=np.uint8), initial=0))


def frame(packet_type: int, payload: bytes = b"") -> bytes:
    """A 132-byte frame: header, type, payload zero-padded to 129 bytes, checksum."""
    if len(payload) > PAYLOAD_BYTES:
        raise PacketError(f"a packet payload is at most {PAYLOAD_BYTES} bytes, got {len(payload)}")
    body = bytes([HEADER, packet_type]) + payload.ljust(PAYLOAD_BYTES, b"\0")
    return body + bytes([xor_checksum(body)])


def _message_payload(message: Message) -> bytes:
    return message.data + bytes([message.type])


def _check_message(message: object) -> None:
    if not isinstance(message, Message):
        raise PacketError(f"expected a Message, got {message!r}")


@dataclass(frozen=True)
class Stop:
    """End any repeating broadcast (the OHC goes quiet)."""

    TYPE: ClassVar[PacketType] = PacketType.STOP

    def encode(self) -> bytes:
        return frame(self.TYPE)


@dataclass(frozen=True)
class LedToggle:
    """Toggle the OHC's own LED (a link check you can see)."""

    TYPE: ClassVar[PacketType] = PacketType.LEDTOGGLE

    def encode(self) -> bytes:
        return frame(self.TYPE)


@dataclass(frozen=True)
class ForwardMsg:
    """A message the OHC adds the CRC to and repeats over IR (~every 10 ms) until the next packet."""

    message: Message
    TYPE: ClassVar[PacketType] = PacketType.FORWARDMSG

    def __post_init__(self) -> None:
        _check_message(self.message)

    def encode(self) -> bytes:
        return frame(self.TYPE, _message_payload(self.message))


@dataclass(frozen=True)
class ForwardMsgSingle:
    """As ForwardMsg, but the OHC sends the message once."""

    message: Message
    TYPE: ClassVar[PacketType] = PacketType.FORWARDMSGSINGLE

    def __post_init__(self) -> None:
        _check_message(self.message)

    def encode(self) -> bytes:
        return frame(self.TYPE, _message_payload(self.message))


@dataclass(frozen=True)
class ForwardRawMsg:
    """A whole 12-byte message, CRC included (sent as given, so it may carry a wrong CRC); repeated."""

    raw: bytes
    TYPE: ClassVar[PacketType] = PacketType.FORWARDRAWMSG

    def __post_init__(self) -> None:
        if not isinstance(self.raw, bytes | bytearray) or len(self.raw) != MESSAGE_BYTES:
            raise PacketError(f"a raw message is {MESSAGE_BYTES} bytes, got {self.raw!r}")
        object.__setattr__(self, "raw", bytes(self.raw))

    @classmethod
    def of(cls, message: Message) -> ForwardRawMsg:
        """The raw packet of a message with its correct CRC."""
        return cls(message.to_bytes())

    def encode(self) -> bytes:
        return frame(self.TYPE, self.raw)


@dataclass(frozen=True)
class BootPage:
    """One 128-byte page of program flash; the OHC sends it once as 22 IR messages."""

    page: int
    data: bytes
    TYPE: ClassVar[PacketType] = PacketType.BOOTPAGE

    def __post_init__(self) -> None:
        if not isinstance(self.page, int) or not 0 <= self.page < MAX_PAGES:
            raise PacketError(f"a page number is 0..{MAX_PAGES - 1}, got {self.page!r}")
        if not isinstance(self.data, bytes | bytearray) or len(self.data) != PAGE_SIZE:
            raise PacketError(f"a boot page is {PAGE_SIZE} bytes, got {len(self.data)}")
        object.__setattr__(self, "data", bytes(self.data))

    def encode(self) -> bytes:
        return frame(self.TYPE, bytes([self.page]) + self.data)


@dataclass(frozen=True)
class GpsFrame:
    """Up to 16 pose entries, each sent once as a GPS message."""

    entries: tuple[GpsEntry, ...]
    TYPE: ClassVar[PacketType] = PacketType.GPSFRAME

    def __post_init__(self) -> None:
        object.__setattr__(self, "entries", tuple(self.entries))
        for entry in self.entries:
            if not isinstance(entry, GpsEntry):
                raise PacketError(f"expected a GpsEntry, got {entry!r}")
        encode_entries(self.entries)

    def encode(self) -> bytes:
        return frame(self.TYPE, encode_entries(self.entries))


Packet = Stop | LedToggle | ForwardMsg | ForwardMsgSingle | ForwardRawMsg | BootPage | GpsFrame


def decode_packet(data: bytes) -> Packet:
    """Parse one 132-byte frame; refuse a wrong length, header, checksum or type."""
    if len(data) != PACKET_SIZE:
        raise PacketError(f"a packet is {PACKET_SIZE} bytes, got {len(data)}")
    if data[0] != HEADER:
        raise PacketError(f"a packet starts with 0x{HEADER:02X}, got 0x{data[0]:02X}")
    if xor_checksum(data) != 0:
        raise PacketError(f"packet checksum mismatch (byte 131 is 0x{data[131]:02X})")
    try:
        packet_type = PacketType(data[1])
    except ValueError:
        raise PacketError(f"unknown packet type {data[1]}") from None
    payload = data[2:-1]
    if packet_type is PacketType.STOP:
        return Stop()
    if packet_type is PacketType.LEDTOGGLE:
        return LedToggle()
    if packet_type in (PacketType.FORWARDMSG, PacketType.FORWARDMSGSINGLE):
        message = Message(payload[:DATA_BYTES], payload[DATA_BYTES])
        if packet_type is PacketType.FORWARDMSG:
            return ForwardMsg(message)
        return ForwardMsgSingle(message)
    if packet_type is PacketType.FORWARDRAWMSG:
        return ForwardRawMsg(payload[:MESSAGE_BYTES])
    if packet_type is PacketType.BOOTPAGE:
        return BootPage(payload[0], payload[1 : 1 + PAGE_SIZE])
    return GpsFrame(decode_entries(payload))

"""Robot messages (kilolib ``message_t``): 9 data bytes, a type byte and a 16-bit CRC.

The OHC forwards these over IR. On the wire a message is 12 bytes: data, type, CRC low byte,
CRC high byte. A robot discards a message whose CRC does not match.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

from ohc_protocol.crc import message_crc
from ohc_protocol.errors import PacketError

DATA_BYTES = 9
MESSAGE_BYTES = 12
USER_TYPE_MAX = 127


class MessageType(IntEnum):
    """Message types (byte 11 of a FORWARDMSG); user messages use 0..127."""

    NORMAL = 0x00
    GPS = 0x01
    BOOT = 0x80
    BOOTPGM_PAGE = 0x81
    BOOTPGM_SIZE = 0x82
    RESET = 0x83
    SLEEP = 0x84
    WAKEUP = 0x85
    CHARGE = 0x86
    VOLTAGE = 0x87
    RUN = 0x88
    READUID = 0x89
    CALIB = 0x8A


def check_byte(name: str, value: int) -> None:
    """Refuse a field that does not fit one unsigned byte."""
    if not isinstance(value, int) or not 0 <= value <= 255:
        raise PacketError(f"{name} must be one byte (0..255), got {value!r}")


@dataclass(frozen=True)
class Message:
    """One robot message: ``data`` is exactly 9 bytes, ``type`` one byte (see MessageType)."""

    data: bytes
    type: int

    def __post_init__(self) -> None:
        if not isinstance(self.data, bytes | bytearray) or len(self.data) != DATA_BYTES:
            raise PacketError(f"a message has {DATA_BYTES} data bytes, got {self.data!r}")
        object.__setattr__(self, "data", bytes(self.data))
        check_byte("message type", self.type)
        object.__setattr__(self, "type", int(self.type))

    @property
    def crc(self) -> int:
        """The CRC-16/MCRF4XX a robot checks, over data then type."""
        return message_crc(self.data, self.type)

    def to_bytes(self) -> bytes:
        """The 12 bytes of ``message_t``: data, type, CRC little-endian."""
        crc = self.crc
        return self.data + bytes([self.type, crc & 0xFF, crc >> 8])

    @classmethod
    def from_bytes(cls, raw: bytes) -> Message:
        """Parse 12 message bytes; a CRC mismatch is refused, as a robot would discard it."""
        if len(raw) != MESSAGE_BYTES:
            raise PacketError(f"a raw message is {MESSAGE_BYTES} bytes, got {len(raw)}")
        message = cls(bytes(raw[:DATA_BYTES]), raw[DATA_BYTES])
        received = raw[10] | raw[11] << 8
        if received != message.crc:
            raise PacketError(
                f"message CRC mismatch: received 0x{received:04X}, computed 0x{message.crc:04X}"
            )
        return message

    @classmethod
    def command(cls, msg_type: MessageType) -> Message:
        """A system command (RUN, SLEEP, ...) with all-zero data, as kilogui sends it."""
        return cls(bytes(DATA_BYTES), int(msg_type))


def user_message(data: bytes, msg_type: int = MessageType.NORMAL) -> Message:
    """A user message: up to 9 data bytes (zero-padded) and a type in 0..127."""
    if len(data) > DATA_BYTES:
        raise PacketError(f"a message carries at most {DATA_BYTES} data bytes, got {len(data)}")
    if not isinstance(msg_type, int) or not 0 <= msg_type <= USER_TYPE_MAX:
        raise PacketError(
            f"a user message type is 0..{USER_TYPE_MAX}, got {msg_type!r} "
            "(types 128..255 are system commands with their own packets)"
        )
    return Message(bytes(data).ljust(DATA_BYTES, b"\0"), msg_type)


def boot_size_message(page_count: int) -> Message:
    """The BOOTPGM_SIZE message that tells bootloading robots how many pages to expect."""
    check_byte("page count", page_count)
    return Message(bytes([page_count]) + bytes(DATA_BYTES - 1), MessageType.BOOTPGM_SIZE)

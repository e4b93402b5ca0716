"""Packet and IR message type numbers of the OHC and kilolib, and the 12-byte IR message.

The numbers have their home in ``ohc_protocol``; the names here are bound from it.

An IR message is 9 data bytes, a type byte and the CRC-16/MCRF4XX of those 10 bytes, sent
low byte first (kilobot-facts.md). The CRC itself comes from ``ohc_protocol.crc``.
"""

from __future__ import annotations

from ohc_protocol.calib import CalibMode
from ohc_protocol.crc import message_crc
from ohc_protocol.messages import MessageType
from ohc_protocol.packets import PacketType

# Serial packet types (byte 1 of a 132-byte packet): names bound from ohc_protocol.
PACKET_STOP = int(PacketType.STOP)
PACKET_LEDTOGGLE = int(PacketType.LEDTOGGLE)
PACKET_FORWARDMSG = int(PacketType.FORWARDMSG)
PACKET_FORWARDRAWMSG = int(PacketType.FORWARDRAWMSG)
PACKET_BOOTPAGE = int(PacketType.BOOTPAGE)
PACKET_GPSFRAME = int(PacketType.GPSFRAME)
PACKET_FORWARDMSGSINGLE = int(PacketType.FORWARDMSGSINGLE)

PACKET_NAMES = {int(kind): kind.name for kind in PacketType}

# IR message types (byte 9 of a message): names bound from ohc_protocol.
MSG_NORMAL = int(MessageType.NORMAL)
MSG_GPS = int(MessageType.GPS)
MSG_BOOT = int(MessageType.BOOT)
MSG_BOOTPGM_PAGE = int(MessageType.BOOTPGM_PAGE)
MSG_BOOTPGM_SIZE = int(MessageType.BOOTPGM_SIZE)
MSG_RESET = int(MessageType.RESET)
MSG_SLEEP = int(MessageType.SLEEP)
MSG_WAKEUP = int(MessageType.WAKEUP)
MSG_CHARGE = int(MessageType.CHARGE)
MSG_VOLTAGE = int(MessageType.VOLTAGE)
MSG_RUN = int(MessageType.RUN)
MSG_READUID = int(MessageType.READUID)
MSG_CALIB = int(MessageType.CALIB)

MESSAGE_NAMES = {int(kind): kind.name for kind in MessageType}

# CALIB modes (data[0] of a CALIB message).
CALIB_SAVE = int(CalibMode.SAVE)
CALIB_UID = int(CalibMode.UID)
CALIB_TURN_LEFT = int(CalibMode.TURN_LEFT)
CALIB_TURN_RIGHT = int(CalibMode.TURN_RIGHT)
CALIB_STRAIGHT = int(CalibMode.STRAIGHT)


def message_name(msg_type: int) -> str:
    """A readable name of an IR message type (user types 2..127 are "USER n")."""
    return MESSAGE_NAMES.get(
        msg_type, f"USER {msg_type}" if msg_type < 0x80 else f"0x{msg_type:02X}"
    )


def ir_message(data: bytes, msg_type: int) -> bytes:
    """The 12 bytes the OHC puts on the air: data, type, CRC low byte, CRC high byte."""
    crc = message_crc(data, msg_type)
    return bytes(data) + bytes([msg_type, crc & 0xFF, crc >> 8])


def crc_ok(message: bytes) -> bool:
    """Whether a 12-byte IR message carries the CRC a robot accepts."""
    return message_crc(message[:9], message[9]) == message[10] | (message[11] << 8)

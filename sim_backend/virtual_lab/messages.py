"""Packet and IR message type numbers of the OHC and kilolib, and the 12-byte IR message.

An IR message is 9 data bytes, a type byte and the CRC-16/MCRF4XX of those 10 bytes, sent
low byte first (kilobot-facts.md). The CRC itself comes from ``ohc_protocol.crc``.
"""

from __future__ import annotations

from ohc_protocol.crc import message_crc

# Serial packet types (byte 1 of a 132-byte packet).
PACKET_STOP = 0
PACKET_LEDTOGGLE = 1
PACKET_FORWARDMSG = 2
PACKET_FORWARDRAWMSG = 3
PACKET_BOOTPAGE = 4
PACKET_GPSFRAME = 5
PACKET_FORWARDMSGSINGLE = 6

PACKET_NAMES = {
    PACKET_STOP: "STOP",
    PACKET_LEDTOGGLE: "LEDTOGGLE",
    PACKET_FORWARDMSG: "FORWARDMSG",
    PACKET_FORWARDRAWMSG: "FORWARDRAWMSG",
    PACKET_BOOTPAGE: "BOOTPAGE",
    PACKET_GPSFRAME: "GPSFRAME",
    PACKET_FORWARDMSGSINGLE: "FORWARDMSGSINGLE",
}

# IR message types (byte 9 of a message).
MSG_NORMAL = 0x00
MSG_GPS = 0x01
MSG_BOOT = 0x80
MSG_BOOTPGM_PAGE = 0x81
MSG_BOOTPGM_SIZE = 0x82
MSG_RESET = 0x83
MSG_SLEEP = 0x84
MSG_WAKEUP = 0x85
MSG_CHARGE = 0x86
MSG_VOLTAGE = 0x87
MSG_RUN = 0x88
MSG_READUID = 0x89
MSG_CALIB = 0x8A

MESSAGE_NAMES = {
    MSG_NORMAL: "NORMAL",
    MSG_GPS: "GPS",
    MSG_BOOT: "BOOT",
    MSG_BOOTPGM_PAGE: "BOOTPGM_PAGE",
    MSG_BOOTPGM_SIZE: "BOOTPGM_SIZE",
    MSG_RESET: "RESET",
    MSG_SLEEP: "SLEEP",
    MSG_WAKEUP: "WAKEUP",
    MSG_CHARGE: "CHARGE",
    MSG_VOLTAGE: "VOLTAGE",
    MSG_RUN: "RUN",
    MSG_READUID: "READUID",
    MSG_CALIB: "CALIB",
}

# CALIB modes (data[0] of a CALIB message).
CALIB_SAVE = 0
CALIB_UID = 1
CALIB_TURN_LEFT = 2
CALIB_TURN_RIGHT = 3
CALIB_STRAIGHT = 4

MESSAGE_SIZE = 12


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

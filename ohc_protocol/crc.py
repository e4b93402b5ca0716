"""CRC-16/MCRF4XX, the checksum of a kilolib message (10 bytes: 9 data + type).

Reflected polynomial 0x8408, initial value 0xFFFF, no final XOR; check value of b"123456789"
is 0x6F91. ``message_crc`` serves one message, ``message_crc_array`` a whole array of them.
"""

from __future__ import annotations

import numpy as np

POLYNOMIAL_REFLECTED = 0x8408
INITIAL_VALUE = 0xFFFF


def _byte_table() -> np.ndarray:
    """The 256-entry table of the reflected CRC for one byte."""
    table = np.arange(256, dtype=np.uint32)
    for _ in range(8):
        table = np.where(table & 1, (table >> 1) ^ POLYNOMIAL_REFLECTED, table >> 1)
    return table.astype(np.uint16)


CRC_TABLE = _byte_table()


def crc16_mcrf4xx(data: bytes | bytearray | memoryview) -> int:
    """The CRC-16/MCRF4XX of a byte string."""
    crc = INITIAL_VALUE
    for byte in bytes(data):
        crc = (crc >> 8) ^ int(CRC_TABLE[(crc ^ byte) & 0xFF])
    return crc


def message_crc(data: bytes | bytearray | memoryview, msg_type: int) -> int:
    """The CRC a robot checks on a message: over the 9 data bytes then the type byte."""
    payload = bytes(data)
    if len(payload) != 9:
        raise ValueError(f"a kilolib message has 9 data bytes, got {len(payload)}")
    if not 0 <= msg_type <= 255:
        raise ValueError(f"a message type is one byte (0..255), got {msg_type}")
    return crc16_mcrf4xx(payload + bytes([msg_type]))


def message_crc_array(data: np.ndarray, msg_type: np.ndarray | int) -> np.ndarray:
    """The message CRC of many messages at once.

    ``data`` is uint8 shaped (..., 9); ``msg_type`` broadcasts against ``data[..., 0]``.
    Returns uint16 shaped like ``data[..., 0]``.
    """
    data = np.asarray(data, dtype=np.uint8)
    if data.shape[-1] != 9:
        raise ValueError(f"messages must have 9 data bytes on the last axis, got {data.shape}")
    types = np.broadcast_to(np.asarray(msg_type, dtype=np.uint8), data.shape[:-1])
    crc = np.full(data.shape[:-1], INITIAL_VALUE, dtype=np.uint16)
    columns = [data[..., k] for k in range(9)] + [types]
    for column in columns:
        crc = (crc >> np.uint16(8)) ^ CRC_TABLE[(crc ^ column) & 0xFF]
    return crc

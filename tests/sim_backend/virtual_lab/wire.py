"""Bytes a test sends to the virtual OHC, built from the spec (not from ohc_protocol's encoder)."""

from __future__ import annotations

import time
from functools import reduce

import serial

FORWARDMSG = 2
BOOTPAGE = 4


def packet(kind: int, payload: bytes = b"") -> bytes:
    """0x55, type, payload zero-padded to 129 bytes, XOR of the 131 bytes before."""
    body = bytes([0x55, kind]) + payload.ljust(129, b"\x00")
    return body + bytes([reduce(lambda a, b: a ^ b, body, 0)])


def command(msg_type: int, data: bytes = b"") -> bytes:
    """A FORWARDMSG packet: nine data bytes then the message type."""
    return packet(FORWARDMSG, data.ljust(9, b"\x00") + bytes([msg_type]))


def open_port(path: str) -> serial.Serial:
    """The lab's pty opened as the station would: 38400 8N1, no flow control."""
    return serial.Serial(path, 38400, timeout=0.1, rtscts=False, xonxoff=False)


def upload(port: serial.Serial, image: bytes, passes: int, pace_s: float) -> None:
    """kilogui's loop: size packet then every page, ``pace_s`` apart, for ``passes`` passes."""
    pages = [image[i : i + 128] for i in range(0, len(image), 128)]
    for _ in range(passes):
        for frame in [command(0x82, bytes([len(pages)]))] + [
            packet(BOOTPAGE, bytes([n]) + page) for n, page in enumerate(pages)
        ]:
            port.write(frame)
            time.sleep(pace_s)

"""The OHC firmware's serial framing rule, written from the spec (not the station's decoder).

The firmware keeps the last 132 bytes received in a ring buffer with a running XOR; after
every byte it accepts the window if its oldest byte is 0x55 and the XOR of all 132 bytes is
0. Nothing is reset after a hit, so overlapping windows can match too, exactly as on the
hardware. The search over a chunk of bytes is vectorised with a prefix XOR.

The rule never looks at the type byte, so a window that is not a packet sent can be accepted:
a STOP ends in 0x55 (its checksum), so the last byte of one STOP and the first 131 bytes of
a STOP right after it start with 0x55 and XOR to zero, a window of type 0x55. The firmware
treats every accepted window as a new packet (``firmware.py`` says what one of unknown type
does).
"""

from __future__ import annotations

import numpy as np

from ohc_protocol.packets import HEADER as PACKET_HEADER
from ohc_protocol.packets import PACKET_SIZE


class SlidingWindow:
    """The OHC's 132-byte receive window; starts as all zeros, like the firmware's buffer."""

    def __init__(self) -> None:
        self._history = np.zeros(PACKET_SIZE - 1, dtype=np.uint8)

    def next_packet(self, data: bytes | bytearray | memoryview) -> tuple[int, bytes | None]:
        """Feed bytes until the first accepted window; return (bytes consumed, packet or None).

        All of ``data`` is consumed when no window matches; otherwise consumption stops at the
        byte that completed the packet, so the caller can act before feeding the rest.
        """
        chunk = np.frombuffer(bytes(data), dtype=np.uint8)
        if chunk.size == 0:
            return 0, None
        buffer = np.concatenate([self._history, chunk])
        prefix = np.zeros(buffer.size + 1, dtype=np.uint8)
        np.bitwise_xor.accumulate(buffer, out=prefix[1:])
        ends = np.arange(PACKET_SIZE - 1, buffer.size)  # index of the newest byte of a window
        window_xor = prefix[ends + 1] ^ prefix[ends + 1 - PACKET_SIZE]
        hits = np.flatnonzero((buffer[ends + 1 - PACKET_SIZE] == PACKET_HEADER) & (window_xor == 0))
        if hits.size == 0:
            self._history = buffer[-(PACKET_SIZE - 1) :].copy()
            return int(chunk.size), None
        end = int(ends[hits[0]])
        self._history = buffer[end + 2 - PACKET_SIZE : end + 1].copy()
        return end + 2 - PACKET_SIZE, bytes(buffer[end + 1 - PACKET_SIZE : end + 1])

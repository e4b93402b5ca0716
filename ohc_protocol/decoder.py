"""A byte-stream decoder applying the OHC firmware's own sliding-window rule.

The OHC keeps the last 132 received bytes in a ring buffer (initially zero) and, after every
byte, accepts the window if it starts with 0x55 and XORs to zero. It never resets the buffer,
so it resynchronises by itself and drops bad packets silently. This decoder finds exactly the
windows the firmware would accept, vectorised over each chunk fed to it.

The rule looks at no type byte, so windows other than the packets sent can be accepted too:
a STOP ends in 0x55 (its checksum), and that byte with the first 131 bytes of a STOP right
after it is a window that starts with 0x55 and XORs to zero, of type 0x55. The firmware
(kilolib ohc.c) flags every accepted window as a new packet and its main loop switches on the
type with no default case, so a window of unknown type ends a repeating broadcast, replaces a
packet waiting in the one-packet buffer, and does nothing else.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ohc_protocol.errors import PacketError
from ohc_protocol.packets import HEADER, PACKET_SIZE, Packet, PacketType, decode_packet

KNOWN_TYPES = frozenset(int(kind) for kind in PacketType)


def accepted_windows(stream: np.ndarray) -> np.ndarray:
    """Start indices of every 132-byte window in ``stream`` that starts with 0x55 and XORs to 0."""
    stream = np.asarray(stream, dtype=np.uint8)
    count = stream.size - PACKET_SIZE + 1
    if count <= 0:
        return np.empty(0, dtype=np.intp)
    prefix = np.concatenate([np.zeros(1, dtype=np.uint8), np.bitwise_xor.accumulate(stream)])
    starts = np.arange(count)
    valid = (stream[:count] == HEADER) & ((prefix[starts + PACKET_SIZE] ^ prefix[starts]) == 0)
    return np.flatnonzero(valid)


@dataclass
class StreamDecoder:
    """Feed it bytes as they arrive; it returns the packets of known type the OHC would act on.

    ``frames`` counts every window the firmware would accept; of those, ``unknown`` counts the
    ones of unknown type (on the OHC they only end a repeat) and ``unparsed`` the ones of known
    type carrying a field this package refuses (such as a page number of 220 or more).
    """

    frames: int = 0
    unknown: int = 0
    unparsed: int = 0
    _tail: bytes = field(default=bytes(PACKET_SIZE - 1), repr=False)

    def feed(self, data: bytes) -> list[Packet]:
        """Decode one chunk of the stream; packets split across chunks are found too."""
        if not data:
            return []
        stream = np.frombuffer(self._tail + bytes(data), dtype=np.uint8)
        self._tail = stream[-(PACKET_SIZE - 1) :].tobytes()
        packets = []
        for start in accepted_windows(stream):
            window = stream[start : start + PACKET_SIZE].tobytes()
            self.frames += 1
            if window[1] not in KNOWN_TYPES:
                self.unknown += 1
                continue
            try:
                packets.append(decode_packet(window))
            except PacketError:
                self.unparsed += 1
        return packets


def decode_stream(data: bytes) -> list[Packet]:
    """All packets of known type the OHC would act on in a whole stream, from a zeroed buffer."""
    return StreamDecoder().feed(data)

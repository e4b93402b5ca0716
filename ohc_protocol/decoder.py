"""A byte-stream decoder applying the OHC firmware's own sliding-window rule.

The OHC keeps the last 132 received bytes in a ring buffer (initially zero) and, after every
byte, accepts the window if it starts with 0x55 and XORs to zero. It never resets the buffer,
so it resynchronises by itself and drops bad packets silently. This decoder finds exactly the
windows the firmware would accept, vectorised over each chunk fed to it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ohc_protocol.errors import PacketError
from ohc_protocol.packets import HEADER, PACKET_SIZE, Packet, decode_packet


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
    """Feed it bytes as they arrive; it returns the packets the OHC would act on.

    ``frames`` counts windows the firmware would accept; ``unparsed`` those it would accept
    but then ignore (unknown type) or that carry a field this package refuses.
    """

    frames: int = 0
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
            self.frames += 1
            try:
                packets.append(decode_packet(stream[start : start + PACKET_SIZE].tobytes()))
            except PacketError:
                self.unparsed += 1
        return packets


def decode_stream(data: bytes) -> list[Packet]:
    """All packets the OHC would act on in a whole byte stream, from a fresh (zeroed) buffer."""
    return StreamDecoder().feed(data)

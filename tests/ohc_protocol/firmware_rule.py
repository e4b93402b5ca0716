"""The OHC's receive interrupt, byte by byte: the reference the vectorised window searches
(the station's decoder, the virtual OHC's framing) are checked against."""

from __future__ import annotations

WINDOW = 132
HEADER = 0x55


def firmware_rule(stream: bytes) -> list[bytes]:
    """Every window the OHC accepts in ``stream``, in order: a zeroed 132-byte ring buffer and
    a running XOR; after each byte, accept the window if its oldest byte is 0x55 and the XOR is 0."""
    ring = bytearray(WINDOW)
    head = 0
    checksum = 0
    accepted = []
    for byte in stream:
        checksum ^= ring[head]
        ring[head] = byte
        checksum ^= byte
        head = (head + 1) % WINDOW
        if ring[head] == HEADER and checksum == 0:
            accepted.append(bytes(ring[head:] + ring[:head]))
    return accepted

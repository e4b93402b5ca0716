"""GPS frames: up to 16 pose entries that the OHC sends once each as a GPS message.

Each entry is 8 little-endian bytes: id u16, x i16, y i16, theta i8, one spare byte. The OHC
stops at the first all-zero entry, so an all-zero entry cannot be sent inside a frame.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from ohc_protocol.errors import PacketError

ENTRY_BYTES = 8
MAX_ENTRIES = 16
_ENTRY = struct.Struct("<HhhbB")


def _check_range(name: str, value: int, low: int, high: int) -> None:
    if not isinstance(value, int) or not low <= value <= high:
        raise PacketError(f"GPS {name} must be in {low}..{high}, got {value!r}")


@dataclass(frozen=True)
class GpsEntry:
    """One robot's pose for a GPS frame; units are whatever the robots' program expects."""

    id: int
    x: int
    y: int
    theta: int

    def __post_init__(self) -> None:
        _check_range("id", self.id, 0, 0xFFFF)
        _check_range("x", self.x, -0x8000, 0x7FFF)
        _check_range("y", self.y, -0x8000, 0x7FFF)
        _check_range("theta", self.theta, -0x80, 0x7F)

    @property
    def is_terminator(self) -> bool:
        """True for the all-zero entry at which the OHC stops reading a frame."""
        return self.id == 0 and self.x == 0 and self.y == 0 and self.theta == 0

    def to_bytes(self) -> bytes:
        """The 8 bytes of the entry."""
        return _ENTRY.pack(self.id, self.x, self.y, self.theta, 0)

    @classmethod
    def from_bytes(cls, raw: bytes) -> GpsEntry:
        """Parse 8 entry bytes (the spare byte is ignored, as the robots ignore it)."""
        ident, x, y, theta, _spare = _ENTRY.unpack(raw)
        return cls(ident, x, y, theta)


def encode_entries(entries: tuple[GpsEntry, ...]) -> bytes:
    """The payload bytes of a GPS frame's entries, refusing what the OHC would truncate."""
    if len(entries) > MAX_ENTRIES:
        raise PacketError(f"a GPS frame holds at most {MAX_ENTRIES} entries, got {len(entries)}")
    for index, entry in enumerate(entries):
        if entry.is_terminator:
            raise PacketError(
                f"GPS entry {index} is all zero; the OHC stops reading a frame at such an entry"
            )
    return b"".join(entry.to_bytes() for entry in entries)


def decode_entries(payload: bytes) -> tuple[GpsEntry, ...]:
    """The entries of a GPS frame payload, up to the first all-zero entry (as the OHC reads)."""
    entries = []
    for start in range(0, MAX_ENTRIES * ENTRY_BYTES, ENTRY_BYTES):
        raw = payload[start : start + ENTRY_BYTES]
        if len(raw) < ENTRY_BYTES or raw == bytes(ENTRY_BYTES):
            break
        entries.append(GpsEntry.from_bytes(raw))
    return tuple(entries)

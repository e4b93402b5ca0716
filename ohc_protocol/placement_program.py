"""The station's placement program: the addressed move messages it takes over the OHC.

firmware/placement.c turns a robot left, right or drives it straight with its calibrated
motor values for a number of ticks, then stops it. Each move is one user message of type
``PLACEMENT_TYPE``; data: uid (u16 little-endian), sequence, move, ticks (u16
little-endian). The OHC repeats a message until the next packet, so a robot acts once per
new sequence number: give each move to a robot a sequence other than its last. A stop may
go to every robot (``EVERY_ROBOT``); a move is addressed to one.
firmware/include/station_messages.h holds the same numbers for the C side.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

from ohc_protocol.calib import UID_MAX
from ohc_protocol.calibration_program import EVERY_ROBOT
from ohc_protocol.errors import PacketError
from ohc_protocol.messages import DATA_BYTES, Message, check_byte

PLACEMENT_TYPE = 0x43
TICKS_MAX = 0xFFFF


class Move(IntEnum):
    """data[3]: what the robot does."""

    STOP = 0
    FORWARD = 1
    LEFT = 2
    RIGHT = 3


@dataclass(frozen=True)
class PlacementMove:
    """Robot ``uid`` moves (``move``) for ``ticks`` kilo_ticks with its calibrated values, then
    stops; ``sequence`` (0..255) tells a new move from the OHC's repeats of the last."""

    uid: int
    sequence: int
    move: Move
    ticks: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.uid, int) or not 0 <= self.uid <= UID_MAX:
            raise PacketError(f"a robot uid is 0..{UID_MAX}, got {self.uid!r}")
        check_byte("sequence", self.sequence)
        try:
            object.__setattr__(self, "move", Move(self.move))
        except ValueError:
            names = ", ".join(f"{m.value} {m.name}" for m in Move)
            raise PacketError(f"a placement move is one of {names}; got {self.move!r}") from None
        if self.move == Move.STOP:
            if self.ticks != 0:
                raise PacketError(f"a stop takes no ticks, got {self.ticks!r}")
            return
        if self.uid == EVERY_ROBOT:
            raise PacketError(
                f"a placement move drives one robot: address it by uid, not to every robot "
                f"(0x{EVERY_ROBOT:04X})"
            )
        ticks = self.ticks
        if not isinstance(ticks, int) or isinstance(ticks, bool) or not 1 <= ticks <= TICKS_MAX:
            raise PacketError(f"a move's ticks must be 1..{TICKS_MAX}, got {ticks!r}")

    def to_message(self) -> Message:
        """The user message the OHC forwards."""
        t = self.ticks
        data = bytes([self.uid & 0xFF, self.uid >> 8, self.sequence, self.move, t & 0xFF, t >> 8])
        return Message(data.ljust(DATA_BYTES, b"\0"), PLACEMENT_TYPE)


def stop_every_robot(sequence: int) -> PlacementMove:
    """Stop every robot in range now."""
    return PlacementMove(EVERY_ROBOT, sequence, Move.STOP)


def decode_placement(message: Message) -> PlacementMove:
    """The move a placement-program message carries; anything else is refused."""
    if message.type != PLACEMENT_TYPE:
        raise PacketError(
            f"not a placement-program message: type 0x{message.type:02X}, "
            f"expected 0x{PLACEMENT_TYPE:02X}"
        )
    d = message.data
    return PlacementMove(d[0] | d[1] << 8, d[2], d[3], d[4] | d[5] << 8)

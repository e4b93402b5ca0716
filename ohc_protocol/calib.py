"""Motor calibration over the OHC: the CALIB message payload (EEPROM addresses: ``kilolib``).

CALIB is a broadcast: every robot in IR range applies the value of the mode. A test mode
(turn left, turn right, straight) makes robots move with the value; SAVE, only after a test,
writes uid and the four motor values to EEPROM and returns the robot to IDLE.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

from ohc_protocol.errors import PacketError
from ohc_protocol.messages import Message, MessageType, check_byte

# kilolib warns: no motor at 255 for more than 50 ms in any 2 s; stay at or below about 90.
MOTOR_SAFE_MAX = 90
UID_MAX = 0xFFFF


class CalibMode(IntEnum):
    """data[0] of a CALIB message: which field the robots apply."""

    SAVE = 0
    UID = 1
    TURN_LEFT = 2
    TURN_RIGHT = 3
    STRAIGHT = 4


@dataclass(frozen=True)
class CalibPayload:
    """A CALIB message's data: mode, uid (u16) and the four motor values (0..255 each).

    Only the field(s) of the mode are used by the robots; the others travel as given.
    """

    mode: CalibMode
    uid: int = 0
    turn_left: int = 0
    turn_right: int = 0
    straight_left: int = 0
    straight_right: int = 0

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "mode", CalibMode(self.mode))
        except ValueError:
            modes = ", ".join(f"{m.value} {m.name}" for m in CalibMode)
            raise PacketError(
                f"calibration mode must be one of {modes}; got {self.mode!r}"
            ) from None
        if not isinstance(self.uid, int) or not 0 <= self.uid <= UID_MAX:
            raise PacketError(f"a robot uid is 0..{UID_MAX}, got {self.uid!r}")
        for name in ("turn_left", "turn_right", "straight_left", "straight_right"):
            check_byte(name, getattr(self, name))

    def to_message(self) -> Message:
        """The CALIB message: [mode, uid low, uid high, tl, tr, sl, sr, 0, 0]."""
        data = bytes(
            [
                self.mode,
                self.uid & 0xFF,
                self.uid >> 8,
                self.turn_left,
                self.turn_right,
                self.straight_left,
                self.straight_right,
                0,
                0,
            ]
        )
        return Message(data, MessageType.CALIB)

    @classmethod
    def from_message(cls, message: Message) -> CalibPayload:
        """Read the payload back from a CALIB message."""
        if message.type != MessageType.CALIB:
            raise PacketError(f"not a CALIB message: type 0x{message.type:02X}")
        d = message.data
        return cls(d[0], d[1] | d[2] << 8, d[3], d[4], d[5], d[6])


def calib_uid(uid: int) -> CalibPayload:
    """Set the uid of every robot in range (then SAVE writes it)."""
    return CalibPayload(CalibMode.UID, uid=uid)


def calib_turn_left(value: int) -> CalibPayload:
    """Turn left with the left motor at ``value`` (after a 15 ms full-power spin-up)."""
    return CalibPayload(CalibMode.TURN_LEFT, turn_left=value)


def calib_turn_right(value: int) -> CalibPayload:
    """Turn right with the right motor at ``value``."""
    return CalibPayload(CalibMode.TURN_RIGHT, turn_right=value)


def calib_straight(left: int, right: int) -> CalibPayload:
    """Go straight with the motors at ``left`` and ``right``."""
    return CalibPayload(CalibMode.STRAIGHT, straight_left=left, straight_right=right)


def calib_save() -> CalibPayload:
    """Write the tested values and uid to EEPROM (only robots that were tested act on it)."""
    return CalibPayload(CalibMode.SAVE)


UID_BITS = 16


def readuid_message(bit: int) -> Message:
    """READUID for ``bit`` (0..15): robots whose uid has that bit set turn left, the others
    stand still, so a camera reads every robot's uid at once, bit by bit."""
    if not isinstance(bit, int) or isinstance(bit, bool) or not 0 <= bit < UID_BITS:
        raise PacketError(f"a uid bit is 0..{UID_BITS - 1}, got {bit!r}")
    return Message(bytes([bit]) + bytes(8), MessageType.READUID)

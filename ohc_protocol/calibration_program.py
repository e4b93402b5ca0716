"""The station's calibration program: the addressed user messages it takes over the OHC.

firmware/calibration.c writes a robot's motor values, uid and distance tables to kilolib's
EEPROM addresses, and runs motion checks. Each command is one user message of type
``CALIBRATION_TYPE``; data: uid (u16 little-endian, ``EVERY_ROBOT`` for motions only),
command, sequence, then up to five argument bytes. The OHC repeats a message until the next
packet, so a robot acts once per new (command, sequence): give each command its own sequence.
firmware/include/station_messages.h holds the same numbers for the C side.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import ClassVar, Literal

from ohc_protocol.calib import UID_MAX
from ohc_protocol.errors import PacketError
from ohc_protocol.kilolib import EEPROM_IR_TABLE_ENTRIES
from ohc_protocol.messages import DATA_BYTES, Message, check_byte

CALIBRATION_TYPE = 0x40
EVERY_ROBOT = 0xFFFF
IR_LAST_START = EEPROM_IR_TABLE_ENTRIES - 2  # each message carries two table entries
IR_VALUE_MAX = 0xFFFF
DURATION_MAX_TICKS = 0xFFFF


class CalCommand(IntEnum):
    """data[2]: what the robot does."""

    MOTORS = 1
    UID = 2
    IR_LOW = 3
    IR_HIGH = 4
    MOTION_CHECK = 5
    DRIVE = 6
    STOP = 7


class CheckMotion(IntEnum):
    """The motion of a motion check, driven with the robot's calibrated values."""

    FORWARD = 1
    LEFT = 2
    RIGHT = 3


def _check_u16(name: str, value: int) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value <= 0xFFFF:
        raise PacketError(f"{name} must be 0..65535, got {value!r}")


@dataclass(frozen=True)
class CalibrationCommand:
    """Fields every command has: the robot's uid and the command's sequence number (0..255)."""

    uid: int
    sequence: int

    command: ClassVar[CalCommand]
    broadcast_allowed: ClassVar[bool] = False

    def __post_init__(self) -> None:
        if not isinstance(self.uid, int) or not 0 <= self.uid <= UID_MAX:
            raise PacketError(f"a robot uid is 0..{UID_MAX}, got {self.uid!r}")
        if self.uid == EVERY_ROBOT and not self.broadcast_allowed:
            raise PacketError(
                f"{type(self).__name__} writes one robot's EEPROM: address it by uid, "
                f"not to every robot (0x{EVERY_ROBOT:04X})"
            )
        check_byte("sequence", self.sequence)
        self._validate()

    def _validate(self) -> None:
        """Check the command's own fields."""

    def arguments(self) -> bytes:
        """The argument bytes (at most five)."""
        return b""

    def to_message(self) -> Message:
        """The user message the OHC forwards."""
        head = bytes([self.uid & 0xFF, self.uid >> 8, self.command, self.sequence])
        return Message((head + self.arguments()).ljust(DATA_BYTES, b"\0"), CALIBRATION_TYPE)


@dataclass(frozen=True)
class WriteMotors(CalibrationCommand):
    """Store the four motor duty cycles (0..255) and use them at once."""

    turn_left: int = 0
    turn_right: int = 0
    straight_left: int = 0
    straight_right: int = 0
    command: ClassVar[CalCommand] = CalCommand.MOTORS

    def _validate(self) -> None:
        for name in ("turn_left", "turn_right", "straight_left", "straight_right"):
            check_byte(name, getattr(self, name))

    def arguments(self) -> bytes:
        return bytes([self.turn_left, self.turn_right, self.straight_left, self.straight_right])


@dataclass(frozen=True)
class WriteUid(CalibrationCommand):
    """Store a new uid (the robot answers to it from the next message on)."""

    new_uid: int = 0
    command: ClassVar[CalCommand] = CalCommand.UID

    def _validate(self) -> None:
        if not isinstance(self.new_uid, int) or not 0 <= self.new_uid < EVERY_ROBOT:
            raise PacketError(
                f"a new uid is 0..{EVERY_ROBOT - 1} (0x{EVERY_ROBOT:04X} addresses every robot), "
                f"got {self.new_uid!r}"
            )

    def arguments(self) -> bytes:
        return bytes([self.new_uid & 0xFF, self.new_uid >> 8])


@dataclass(frozen=True)
class WriteIrTable(CalibrationCommand):
    """Store two entries (readings, u16) of a distance table, from entry ``start`` on."""

    gain: Literal["low", "high"] = "high"
    start: int = 0
    entries: tuple[int, int] = (0, 0)

    @property
    def command(self) -> CalCommand:  # type: ignore[override]
        return CalCommand.IR_LOW if self.gain == "low" else CalCommand.IR_HIGH

    def _validate(self) -> None:
        if self.gain not in ("low", "high"):
            raise PacketError(f"a distance table is 'low' or 'high' gain, got {self.gain!r}")
        if not isinstance(self.start, int) or not 0 <= self.start <= IR_LAST_START:
            raise PacketError(
                f"a table message starts at entry 0..{IR_LAST_START} (two entries each), "
                f"got {self.start!r}"
            )
        entries = tuple(self.entries)
        if len(entries) != 2:
            raise PacketError(f"a table message carries two entries, got {len(entries)}")
        for value in entries:
            _check_u16("a table entry", value)
        object.__setattr__(self, "entries", entries)

    def arguments(self) -> bytes:
        first, second = self.entries
        return bytes([self.start, first >> 8, first & 0xFF, second >> 8, second & 0xFF])


@dataclass(frozen=True)
class MotionCheck(CalibrationCommand):
    """Move with the robot's calibrated values for ``duration_ticks``, then stop."""

    motion: CheckMotion = CheckMotion.FORWARD
    duration_ticks: int = 0
    command: ClassVar[CalCommand] = CalCommand.MOTION_CHECK
    broadcast_allowed: ClassVar[bool] = True

    def _validate(self) -> None:
        try:
            object.__setattr__(self, "motion", CheckMotion(self.motion))
        except ValueError:
            names = ", ".join(f"{m.value} {m.name}" for m in CheckMotion)
            raise PacketError(f"a motion check is one of {names}; got {self.motion!r}") from None
        _check_u16("duration_ticks", self.duration_ticks)

    def arguments(self) -> bytes:
        d = self.duration_ticks
        return bytes([self.motion, d & 0xFF, d >> 8])


@dataclass(frozen=True)
class Drive(CalibrationCommand):
    """Move with the given motor values for ``duration_ticks`` (nothing is stored)."""

    left: int = 0
    right: int = 0
    duration_ticks: int = 0
    command: ClassVar[CalCommand] = CalCommand.DRIVE
    broadcast_allowed: ClassVar[bool] = True

    def _validate(self) -> None:
        check_byte("left", self.left)
        check_byte("right", self.right)
        _check_u16("duration_ticks", self.duration_ticks)

    def arguments(self) -> bytes:
        d = self.duration_ticks
        return bytes([self.left, self.right, d & 0xFF, d >> 8])


@dataclass(frozen=True)
class StopMotion(CalibrationCommand):
    """Stop moving now."""

    command: ClassVar[CalCommand] = CalCommand.STOP
    broadcast_allowed: ClassVar[bool] = True


def ir_table_messages(
    uid: int, gain: Literal["low", "high"], table, first_sequence: int = 0
) -> list[WriteIrTable]:
    """The seven messages that store a whole 14-entry table, sequences counting up (mod 256)."""
    values = [int(v) for v in table]
    if len(values) != EEPROM_IR_TABLE_ENTRIES:
        raise PacketError(
            f"a distance table has {EEPROM_IR_TABLE_ENTRIES} entries, got {len(values)}"
        )
    return [
        WriteIrTable(
            uid,
            (first_sequence + k) % 256,
            gain=gain,
            start=2 * k,
            entries=(values[2 * k], values[2 * k + 1]),
        )
        for k in range(EEPROM_IR_TABLE_ENTRIES // 2)
    ]


def decode_calibration(message: Message) -> CalibrationCommand:
    """The command a calibration-program message carries; anything else is refused."""
    if message.type != CALIBRATION_TYPE:
        raise PacketError(
            f"not a calibration-program message: type 0x{message.type:02X}, "
            f"expected 0x{CALIBRATION_TYPE:02X}"
        )
    d = message.data
    uid, sequence, a = d[0] | d[1] << 8, d[3], d[4:]
    try:
        command = CalCommand(d[2])
    except ValueError:
        raise PacketError(f"unknown calibration command {d[2]}") from None
    if command == CalCommand.MOTORS:
        return WriteMotors(uid, sequence, a[0], a[1], a[2], a[3])
    if command == CalCommand.UID:
        return WriteUid(uid, sequence, a[0] | a[1] << 8)
    if command in (CalCommand.IR_LOW, CalCommand.IR_HIGH):
        gain = "low" if command == CalCommand.IR_LOW else "high"
        return WriteIrTable(uid, sequence, gain, a[0], (a[1] << 8 | a[2], a[3] << 8 | a[4]))
    if command == CalCommand.MOTION_CHECK:
        return MotionCheck(uid, sequence, a[0], a[1] | a[2] << 8)
    if command == CalCommand.DRIVE:
        return Drive(uid, sequence, a[0], a[1], a[2] | a[3] << 8)
    return StopMotion(uid, sequence)

"""The station's calibration program as a simulator controller (the C program's stand-in).

It follows firmware/calibration.c rule for rule, for every robot at once: a robot takes the
first calibration message of a tick (``ohc_protocol.calibration_program``), acts once per new
(command, sequence) addressed to its uid (or to every robot, for motions), writes motor
values, uid and distance-table entries to kilolib's EEPROM addresses (``eeprom_writes``) and
uses new motor values and uid at once, and runs motion checks (its calibrated values) and
drives (given values) for the ticks asked, then stops. A write addressed to every robot is
refused, as the C program refuses it.
"""

from __future__ import annotations

import numpy as np

from ohc_protocol import kilolib
from ohc_protocol.calibration_program import (
    CALIBRATION_TYPE,
    EVERY_ROBOT,
    IR_LAST_START,
    CalCommand,
    CheckMotion,
)
from ohc_protocol.messages import DATA_BYTES
from sim_backend.controllers.interface import (
    Action,
    Controller,
    EepromWrites,
    Robots,
    Sensing,
)

MOTOR_ADDRESSES = np.array(list(kilolib.EEPROM_MOTOR_ADDRESSES.values()), dtype=np.int64)
WRITES = (CalCommand.MOTORS, CalCommand.UID, CalCommand.IR_LOW, CalCommand.IR_HIGH)


class CalibrationProgram(Controller):
    """Addressed EEPROM writes and motion checks (see the module docstring)."""

    name = "calibration"
    state_names = ("idle", "moving")

    def reset(self, robots: Robots) -> None:
        """Every robot idle with the uid and motor values kilolib loaded from EEPROM."""
        shape = robots.shape
        self.uid = robots.uid.astype(np.int64).copy()
        self.values = robots.calibration.astype(np.uint8).copy()  # kilo_turn_left, ...
        self.acted = np.zeros(shape, bool)
        self.last = np.zeros((*shape, 2), np.int64)  # last (command, sequence) acted on
        self.motors = np.zeros((*shape, 2), np.uint8)
        self.motion_end = np.zeros(shape, np.int64)
        self.moving = np.zeros(shape, bool)
        self._writes: EepromWrites | None = None

    def step(self, tick: int, sensing: Sensing) -> Action:
        """Act on this tick's first calibration message, then end motions that are due."""
        self._writes = None
        runs, robots, slot, data = _first_message(sensing, CALIBRATION_TYPE)
        if runs.size:
            self._act(tick, runs, robots, data)
        return timed_motion_action(tick, self.motors, self.moving, self.motion_end)

    def eeprom_writes(self) -> EepromWrites | None:
        """The bytes the last step wrote."""
        return self._writes

    # ----- acting on commands ------------------------------------------------------------
    def _act(self, tick: int, runs: np.ndarray, robots: np.ndarray, data: np.ndarray) -> None:
        """Robots (runs, robots) act on their message ``data`` (k, 9) when it is new to them."""
        uid = data[:, 0].astype(np.int64) | (data[:, 1].astype(np.int64) << 8)
        command, sequence = data[:, 2].astype(np.int64), data[:, 3].astype(np.int64)
        mine = uid == self.uid[runs, robots]
        last = self.last[runs, robots]
        fresh = ~self.acted[runs, robots] | (command != last[:, 0]) | (sequence != last[:, 1])
        take = fresh & (mine | (uid == EVERY_ROBOT))
        runs, robots, data, command, mine = (a[take] for a in (runs, robots, data, command, mine))
        self.last[runs, robots] = np.column_stack([command, data[:, 3]])
        self.acted[runs, robots] = True
        args = data[:, 4:].astype(np.int64)
        writes: list[tuple[np.ndarray, ...]] = []
        # Writes only when addressed; an IR message past the table's last pair is refused.
        is_write = np.isin(command, [int(c) for c in WRITES]) & mine
        motors = is_write & (command == CalCommand.MOTORS)
        if motors.any():
            r, i = runs[motors], robots[motors]
            self.values[r, i] = args[motors, :4]
            writes.append(_bytes(r, i, MOTOR_ADDRESSES[None, :], args[motors, :4]))
        new_uid = is_write & (command == CalCommand.UID)
        if new_uid.any():
            r, i = runs[new_uid], robots[new_uid]
            self.uid[r, i] = args[new_uid, 0] | (args[new_uid, 1] << 8)
            uid_at = np.array([[kilolib.EEPROM_UID, kilolib.EEPROM_UID + 1]])
            writes.append(_bytes(r, i, uid_at, args[new_uid, :2]))
        for gain, base in (
            (CalCommand.IR_LOW, kilolib.EEPROM_IR_LOW_GAIN),
            (CalCommand.IR_HIGH, kilolib.EEPROM_IR_HIGH_GAIN),
        ):
            table = is_write & (command == gain) & (args[:, 0] <= IR_LAST_START)
            if table.any():
                at = base + 2 * args[table, :1] + np.arange(4)[None, :]
                writes.append(_bytes(runs[table], robots[table], at, args[table, 1:5]))
        self._start_motions(tick, runs, robots, command, args)
        if writes:
            self._writes = EepromWrites(
                *(np.concatenate(parts) for parts in zip(*writes, strict=True))
            )

    def _start_motions(self, tick, runs, robots, command, args) -> None:
        """Motion checks (calibrated values), drives (given values) and stops."""
        values = self.values[runs, robots].astype(np.int64)
        left = np.full(runs.size, -1, np.int64)
        right = np.full(runs.size, -1, np.int64)
        duration = np.zeros(runs.size, np.int64)
        check = command == CalCommand.MOTION_CHECK
        motion = args[:, 0]
        forward = check & (motion == CheckMotion.FORWARD)
        turn_left = check & (motion == CheckMotion.LEFT)
        turn_right = check & (motion == CheckMotion.RIGHT)
        left[forward], right[forward] = values[forward, 2], values[forward, 3]
        left[turn_left], right[turn_left] = values[turn_left, 0], 0
        left[turn_right], right[turn_right] = 0, values[turn_right, 1]
        duration[check] = args[check, 1] | (args[check, 2] << 8)
        drive = command == CalCommand.DRIVE
        left[drive], right[drive] = args[drive, 0], args[drive, 1]
        duration[drive] = args[drive, 2] | (args[drive, 3] << 8)
        start = left >= 0
        r, i = runs[start], robots[start]
        self.motors[r, i] = np.column_stack([left[start], right[start]])
        self.moving[r, i] = True
        self.motion_end[r, i] = tick + duration[start]
        stop = command == CalCommand.STOP
        self.motors[runs[stop], robots[stop]] = 0
        self.moving[runs[stop], robots[stop]] = False


def timed_motion_action(
    tick: int, motors: np.ndarray, moving: np.ndarray, motion_end: np.ndarray
) -> Action:
    """End the timed motions due at ``tick`` (in place: motors off, no longer moving) and
    the Action of a station program that only moves: the motors, silent, its state moving."""
    due = moving & (tick >= motion_end)
    motors[due] = 0
    moving[due] = False
    shape = moving.shape
    return Action(
        motors=motors.copy(),
        message=np.zeros((*shape, DATA_BYTES), np.uint8),
        message_type=np.zeros(shape, np.uint8),
        transmit=np.zeros(shape, bool),
        state=moving.astype(np.int8),
    )


def _first_message(sensing: Sensing, msg_type: int):
    """Robots holding a message of ``msg_type`` this tick: (runs, robots, slot, data (k, 9))."""
    slots = sensing.inbox_type.shape[-1]
    filled = np.arange(slots) < sensing.inbox_count[..., None]
    match = filled & (sensing.inbox_type == msg_type)
    has = match.any(axis=-1)
    runs, robots = np.nonzero(has)
    slot = match[runs, robots].argmax(axis=-1)
    return runs, robots, slot, sensing.inbox_data[runs, robots, slot]


def _bytes(runs, robots, addresses, values) -> tuple[np.ndarray, ...]:
    """One write per byte: (k, m) addresses and values for k robots, flattened."""
    m = values.shape[1]
    addresses = np.broadcast_to(addresses, values.shape)
    return (
        np.repeat(runs, m),
        np.repeat(robots, m),
        addresses.reshape(-1).astype(np.int64),
        values.reshape(-1).astype(np.uint8),
    )


def calibration_program() -> CalibrationProgram:
    """The registry's factory for the calibration program."""
    return CalibrationProgram()

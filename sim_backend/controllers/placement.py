"""The station's placement program as a simulator controller (the C program's stand-in).

It follows firmware/placement.c rule for rule, for every robot at once: a robot takes the
first placement message of a tick (``ohc_protocol.placement_program``), acts once per new
sequence addressed to its uid (a stop also when addressed to every robot), turns left, right
or drives straight with its calibrated motor values for the ticks asked, then stops. A move
addressed to every robot, of zero ticks or of an unknown kind stops the robot, as the C
program does. State: 0 waiting, 1 moving.
"""

from __future__ import annotations

import numpy as np

from ohc_protocol.calibration_program import EVERY_ROBOT
from ohc_protocol.placement_program import PLACEMENT_TYPE, Move
from sim_backend.controllers.calibration import _first_message, timed_motion_action
from sim_backend.controllers.interface import Action, Controller, Robots, Sensing


class PlacementProgram(Controller):
    """Addressed timed moves with the robots' calibrated values (see the module docstring)."""

    name = "placement"
    state_names = ("waiting", "moving")

    def reset(self, robots: Robots) -> None:
        """Every robot waiting, with the motor values kilolib loaded from EEPROM."""
        shape = robots.shape
        self.uid = robots.uid.astype(np.int64).copy()
        self.values = robots.calibration.astype(np.int64).copy()  # kilo_turn_left, ...
        self.acted = np.zeros(shape, bool)
        self.last_sequence = np.zeros(shape, np.int64)
        self.motors = np.zeros((*shape, 2), np.uint8)
        self.motion_end = np.zeros(shape, np.int64)
        self.moving = np.zeros(shape, bool)

    def step(self, tick: int, sensing: Sensing) -> Action:
        """Act on this tick's first placement message, then end the moves that are due."""
        runs, robots, _, data = _first_message(sensing, PLACEMENT_TYPE)
        if runs.size:
            self._act(tick, runs, robots, data)
        return timed_motion_action(tick, self.motors, self.moving, self.motion_end)

    def _act(self, tick: int, runs: np.ndarray, robots: np.ndarray, data: np.ndarray) -> None:
        """Robots (runs, robots) act on their message ``data`` (k, 9) when it is new to them."""
        data = data.astype(np.int64)
        uid = data[:, 0] | (data[:, 1] << 8)
        sequence, move, ticks = data[:, 2], data[:, 3], data[:, 4] | (data[:, 5] << 8)
        mine = uid == self.uid[runs, robots]
        fresh = ~self.acted[runs, robots] | (sequence != self.last_sequence[runs, robots])
        take = fresh & (mine | (uid == EVERY_ROBOT))
        runs, robots, sequence, move, ticks, mine = (
            a[take] for a in (runs, robots, sequence, move, ticks, mine)
        )
        self.last_sequence[runs, robots] = sequence
        self.acted[runs, robots] = True
        values = self.values[runs, robots]
        left = np.zeros(runs.size, np.int64)
        right = np.zeros(runs.size, np.int64)
        forward, turn_left, turn_right = (
            mine & (ticks > 0) & (move == m) for m in (Move.FORWARD, Move.LEFT, Move.RIGHT)
        )
        left[forward], right[forward] = values[forward, 2], values[forward, 3]
        left[turn_left] = values[turn_left, 0]
        right[turn_right] = values[turn_right, 1]
        moves = forward | turn_left | turn_right
        self.motors[runs, robots] = np.column_stack([left, right])
        self.moving[runs, robots] = moves
        self.motion_end[runs, robots] = np.where(moves, tick + ticks, 0)


def placement_program() -> PlacementProgram:
    """The registry's factory for the placement program."""
    return PlacementProgram()

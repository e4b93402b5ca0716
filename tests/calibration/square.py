"""A user's program for the tests: drive straight 4 s, pivot left 2 s, and again."""

from __future__ import annotations

import numpy as np

from sim_backend.controllers.interface import Action, Controller

STRAIGHT_TICKS, TURN_TICKS = 124, 62


class Square(Controller):
    """Every robot on its own calibration values: a straight side, a left turn, repeat."""

    name = "square"

    def reset(self, robots):
        self.robots = robots

    def step(self, tick, sensing):
        runs, n = sensing.light.shape
        cal = self.robots.calibration
        turning = tick % (STRAIGHT_TICKS + TURN_TICKS) >= STRAIGHT_TICKS
        motors = cal[..., 2:4].copy()
        if turning:
            motors = np.stack([cal[..., 0], np.zeros_like(cal[..., 0])], axis=-1)
        return Action(
            motors=motors,
            message=np.zeros((runs, n, 9), np.uint8),
            message_type=np.zeros((runs, n), np.uint8),
            transmit=np.zeros((runs, n), bool),
            state=np.full((runs, n), int(turning), np.int8),
        )

"""A user's Python program for the tests: every robot drives straight on its calibration."""

from __future__ import annotations

import numpy as np

from sim_backend.controllers.interface import Action, Controller


class Straight(Controller):
    """Drives straight with the straight calibration values; counts the ticks it ran."""

    name = "straight"

    def reset(self, robots):
        self.robots = robots
        self.ticks_run = np.zeros(robots.shape, np.int64)

    def step(self, tick, sensing):
        runs, n = sensing.light.shape
        self.ticks_run += 1
        return Action(
            motors=self.robots.calibration[..., 2:4].copy(),
            message=np.zeros((runs, n, 9), np.uint8),
            message_type=np.zeros((runs, n), np.uint8),
            transmit=np.zeros((runs, n), bool),
            state=np.ones((runs, n), np.int8),
        )

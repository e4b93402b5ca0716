"""Plain Python controllers for driving the world in tests."""

from __future__ import annotations

import numpy as np

from sim_backend.controllers.interface import Action, Controller, Robots, Sensing


class Scripted(Controller):
    """Every robot applies fixed motor values (per robot) and offers a message with its uid."""

    name = "scripted"

    def __init__(self, motors, transmit: bool = True) -> None:
        self.fixed = np.asarray(motors, dtype=np.uint8)
        self.transmit = transmit
        self.received: list[Sensing] = []

    def reset(self, robots: Robots) -> None:
        self.robots = robots

    def step(self, tick: int, sensing: Sensing) -> Action:
        runs, n = sensing.light.shape
        self.received.append(sensing)
        message = np.zeros((runs, n, 9), np.uint8)
        message[..., 0] = self.robots.uid & 255
        message[..., 1] = tick & 255
        return Action(
            motors=np.broadcast_to(self.fixed, (runs, n, 2)).copy(),
            message=message,
            message_type=np.zeros((runs, n), np.uint8),
            transmit=np.full((runs, n), self.transmit),
            state=np.zeros((runs, n), np.int8),
        )

"""Driving the vectorised PVM controller with scripted sensing (no world)."""

from __future__ import annotations

import numpy as np

from sim_backend.controllers.interface import Robots, Sensing
from sim_backend.controllers.pvm import PVMConfig, PVMController

CAL = (70, 72, 66, 68)  # turn_left, turn_right, straight_left, straight_right
K = 4


def make_controller(algorithm: str, uid: int = 5, turn: str = "left", **options) -> PVMController:
    """A one-robot controller with known calibration and initial turn direction."""
    controller = PVMController(PVMConfig(algorithm=algorithm, initial_turn=turn, **options))
    controller.reset(
        Robots(
            uid=np.array([[uid]], np.int32),
            calibration=np.array([[CAL]], np.uint8),
            rngs=(np.random.default_rng(0),),
        )
    )
    return controller


def message(reading: int, uid: int, success: int = 0, wait: int = 0) -> list[int]:
    """A search message's 9 data bytes."""
    return [reading & 255, reading >> 8, uid & 255, uid >> 8, wait, success, 0, 0, 0]


def sensing(reading: int, messages=()) -> Sensing:
    """One robot's sensing: a reading and (data, type, distance) messages."""
    data = np.zeros((1, 1, K, 9), np.uint8)
    types = np.zeros((1, 1, K), np.uint8)
    dist = np.zeros((1, 1, K), np.int16)
    for k, (payload, msg_type, distance) in enumerate(messages):
        data[0, 0, k] = payload
        types[0, 0, k] = msg_type
        dist[0, 0, k] = distance
    return Sensing(
        light=np.array([[reading]], np.int16),
        inbox_count=np.array([[len(messages)]], np.int16),
        inbox_data=data,
        inbox_type=types,
        inbox_distance=dist,
    )


def drive(controller: PVMController, readings, messages=None, start: int = 0):
    """Step through readings; returns per tick (motors tuple, message list, state code)."""
    out = []
    messages = messages or {}
    for offset, reading in enumerate(readings):
        tick = start + offset
        action = controller.step(tick, sensing(int(reading), messages.get(tick, ())))
        out.append(
            (
                tuple(int(v) for v in action.motors[0, 0]),
                [int(b) for b in action.message[0, 0]],
                int(action.state[0, 0]),
            )
        )
    return out

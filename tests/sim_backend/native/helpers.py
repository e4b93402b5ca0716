"""Test programs and small worlds for the native runtime."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ohc_protocol.messages import DATA_BYTES
from sim_backend.controllers.interface import Robots, Sensing
from sim_backend.world.config import CommsConfig, WorldConfig

PROGRAMS = Path(__file__).parent / "programs"


def program(name: str) -> Path:
    """A test program's source."""
    return PROGRAMS / name


def noisy_world(robots: int = 20, seed: int = 5) -> WorldConfig:
    """The thesis world with distance noise and message loss, so every path is exercised."""
    return WorldConfig(
        robots=robots, seed=seed, comms=CommsConfig(distance_noise_mm=10, msg_success=0.8)
    )


def robots(uids, runs: int = 1, calibration=(70, 71, 65, 66), seed: int = 0) -> Robots:
    """A Robots description for stepping a controller without a world."""
    uid = np.tile(np.asarray(uids, np.int32), (runs, 1))
    cal = np.broadcast_to(np.asarray(calibration, np.uint8), (*uid.shape, 4)).copy()
    return Robots(
        uid=uid, calibration=cal, rngs=tuple(np.random.default_rng(seed + r) for r in range(runs))
    )


def sensing(light, inbox=None, k: int = 2) -> Sensing:
    """One tick's sensing: ``light`` (runs, robots); ``inbox`` maps (run, robot) to a list of
    (data bytes, type, distance mm) messages."""
    light = np.asarray(light, np.int16)
    runs, n = light.shape
    count = np.zeros((runs, n), np.int16)
    data = np.zeros((runs, n, k, DATA_BYTES), np.uint8)
    types = np.zeros((runs, n, k), np.uint8)
    dist = np.zeros((runs, n, k), np.int16)
    for (r, i), messages in (inbox or {}).items():
        for slot, (payload, msg_type, mm) in enumerate(messages):
            data[r, i, slot, : len(payload)] = list(payload)
            types[r, i, slot] = msg_type
            dist[r, i, slot] = mm
        count[r, i] = len(messages)
    return Sensing(light, count, data, types, dist)

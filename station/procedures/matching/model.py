"""What the simulator assumes for each robot's motion, read from a world's motor profiles.

A world robot drives straight at SPEED x e (e: the mean effect of its two straight motor
values) and pivots at TURN_L x e_left or TURN_R x e_right, where a motor value v has effect
(v - offset) / slope inside the active band (sim_backend.world.motion). These are the figures
a matched trial compares the camera's measurements with.
"""

from __future__ import annotations

import numpy as np

from ohc_protocol.kilolib import TICKS_PER_SECOND
from sim_backend.world import motion
from sim_backend.world.world import World


def _effect(value: np.ndarray, offset: np.ndarray, slope: np.ndarray) -> np.ndarray:
    """Motor effects (0 outside the active band), as the world's motor_effect."""
    e = (value - offset) / slope
    return np.where((value > 0) & (e >= motion.BAND_LOW) & (e <= motion.BAND_HIGH), e, 0.0)


def _rates(table: np.ndarray, cal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Straight speeds (..., robots) in mm/s and (left, right) pivot rates (..., robots, 2) in
    deg/s from motor profiles (..., robots, 8) and calibration values (..., robots, 4)."""
    left = _effect(
        cal[..., motion.CAL_STRAIGHT_LEFT], table[..., motion.OFF_L], table[..., motion.SLOPE_L]
    )
    right = _effect(
        cal[..., motion.CAL_STRAIGHT_RIGHT], table[..., motion.OFF_R], table[..., motion.SLOPE_R]
    )
    straight = np.where((left > 0) & (right > 0), 0.5 * (left + right), 0.0)
    speed = table[..., motion.SPEED] * straight * TICKS_PER_SECOND
    turn_left = table[..., motion.TURN_L] * _effect(
        cal[..., motion.CAL_TURN_LEFT], table[..., motion.OFF_L], table[..., motion.SLOPE_L]
    )
    turn_right = table[..., motion.TURN_R] * _effect(
        cal[..., motion.CAL_TURN_RIGHT], table[..., motion.OFF_R], table[..., motion.SLOPE_R]
    )
    pivots = np.degrees(np.stack([turn_left, turn_right], axis=-1)) * TICKS_PER_SECOND
    return speed, pivots


def rates_of(table: np.ndarray, cal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Straight speeds (mm/s) and (left, right) pivot rates (deg/s) the world's motor profiles
    (..., robots, N_PROFILE) give at calibration values (..., robots, 4)."""
    return _rates(table, np.asarray(cal, dtype=float))


def _by_uid(
    uid: np.ndarray, speed: np.ndarray, pivots: np.ndarray
) -> tuple[dict[int, float], dict[int, tuple[float, float]]]:
    uids = uid.tolist()
    return (
        dict(zip(uids, speed.tolist(), strict=True)),
        dict(zip(uids, map(tuple, pivots.tolist()), strict=True)),
    )


def assumed_rates(
    world: World, run: int = 0
) -> tuple[dict[int, float], dict[int, tuple[float, float]]]:
    """Per uid, one run's straight speed (mm/s) and its (left, right) pivot rates (deg/s)."""
    speed, pivots = _rates(world.profiles[run], world.calibration[run].astype(float))
    return _by_uid(world.uid[run], speed, pivots)


def ensemble_rates(
    world: World,
) -> tuple[dict[int, float], dict[int, tuple[float, float]]]:
    """Per uid, the median over a world's runs of ``assumed_rates``: what the simulator assumed
    for each robot when its runs draw the robot's motors afresh (a preset with spread)."""
    speed, pivots = _rates(world.profiles, world.calibration.astype(float))
    return _by_uid(world.uid[0], np.median(speed, axis=0), np.median(pivots, axis=0))

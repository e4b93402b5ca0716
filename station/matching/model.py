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


def assumed_rates(
    world: World, run: int = 0
) -> tuple[dict[int, float], dict[int, tuple[float, float]]]:
    """Per uid, one run's straight speed (mm/s) and its (left, right) pivot rates (deg/s)."""
    table, cal = world.profiles[run], world.calibration[run].astype(float)
    left = _effect(
        cal[:, motion.CAL_STRAIGHT_LEFT], table[:, motion.OFF_L], table[:, motion.SLOPE_L]
    )
    right = _effect(
        cal[:, motion.CAL_STRAIGHT_RIGHT], table[:, motion.OFF_R], table[:, motion.SLOPE_R]
    )
    straight = np.where((left > 0) & (right > 0), 0.5 * (left + right), 0.0)
    speed = table[:, motion.SPEED] * straight * TICKS_PER_SECOND
    turn_left = table[:, motion.TURN_L] * _effect(
        cal[:, motion.CAL_TURN_LEFT], table[:, motion.OFF_L], table[:, motion.SLOPE_L]
    )
    turn_right = table[:, motion.TURN_R] * _effect(
        cal[:, motion.CAL_TURN_RIGHT], table[:, motion.OFF_R], table[:, motion.SLOPE_R]
    )
    pivots = np.degrees(np.column_stack([turn_left, turn_right])) * TICKS_PER_SECOND
    uid = world.uid[run].tolist()
    return (
        dict(zip(uid, speed.tolist(), strict=True)),
        dict(zip(uid, map(tuple, pivots.tolist()), strict=True)),
    )

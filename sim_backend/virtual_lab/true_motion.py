"""What each physical robot really does with the motor values in its EEPROM, by its hidden
truths: the yardstick a calibration is judged by (the calibration benchmark and its tests).

The station never reads these; they read the live world's motor profiles (set from the truths)
and the robots' EEPROM images.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ohc_protocol import kilolib
from sim_backend.world.config import TICKS_PER_SECOND
from sim_backend.world.motion import (
    BAND_HIGH,
    BAND_LOW,
    DRIFT,
    OFF_L,
    OFF_R,
    SLOPE_L,
    SLOPE_R,
    SPEED,
    STEER,
    TURN_L,
    TURN_R,
)

if TYPE_CHECKING:
    from sim_backend.virtual_lab.live import LiveWorld


def _effect(value, offset, slope):
    """A motor's effect at ``value`` (0 outside the active band), robot by robot."""
    e = (value - offset) / slope
    return np.where((e >= BAND_LOW) & (e <= BAND_HIGH), e, 0.0)


def true_figures(live: LiveWorld) -> dict[str, np.ndarray]:
    """Per robot, with the motor values in its EEPROM: pivot rates (deg/s), straight speed
    (mm/s) and heading drift (deg per 10 cm; NaN where it does not drive straight)."""
    table = live.world.profiles[0]
    eeprom = live.swarm.eeprom
    values = np.stack(
        [eeprom[:, a] for a in kilolib.EEPROM_MOTOR_ADDRESSES.values()], axis=1
    ).astype(float)
    ticks = float(TICKS_PER_SECOND)
    left = np.degrees(table[:, TURN_L] * _effect(values[:, 0], table[:, OFF_L], table[:, SLOPE_L]))
    right = np.degrees(table[:, TURN_R] * _effect(values[:, 1], table[:, OFF_R], table[:, SLOPE_R]))
    el = _effect(values[:, 2], table[:, OFF_L], table[:, SLOPE_L])
    er = _effect(values[:, 3], table[:, OFF_R], table[:, SLOPE_R])
    both = (el > 0) & (er > 0)
    e = (el + er) / 2
    speed = np.where(both, table[:, SPEED] * e * ticks, 0.0)
    drift = np.degrees(table[:, DRIFT] * e + table[:, STEER] * (el - er)) * ticks
    with np.errstate(all="ignore"):
        drift_10cm = np.where(both, drift / speed * 100.0, np.nan)
    return {
        "left_deg_s": left * ticks,
        "right_deg_s": right * ticks,
        "speed_mm_s": speed,
        "drift_deg_10cm": drift_10cm,
    }


def reach_of(live: LiveWorld, limit: int = 90) -> dict[str, np.ndarray]:
    """Per robot: the fastest pivot rates (deg/s) and straight speed (mm/s) it can reach with
    motor values up to ``limit`` (inside its motors' active band)."""
    table = live.world.profiles[0]
    top_l = np.minimum(BAND_HIGH, (limit - table[:, OFF_L]) / table[:, SLOPE_L])
    top_r = np.minimum(BAND_HIGH, (limit - table[:, OFF_R]) / table[:, SLOPE_R])
    ticks = float(TICKS_PER_SECOND)
    return {
        "left_deg_s": np.degrees(table[:, TURN_L] * top_l) * ticks,
        "right_deg_s": np.degrees(table[:, TURN_R] * top_r) * ticks,
        "speed_mm_s": table[:, SPEED] * (top_l + top_r) / 2 * ticks,
    }

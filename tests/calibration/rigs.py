"""Backends for the calibration tests: the virtual lab's physical robots, filmed and tracked."""

from __future__ import annotations

import numpy as np

from sim_backend.world.config import WorldConfig
from station.backend.sim import SimBackend
from vision_tracker.roster import Roster


def spread_out(robots: int, seed: int, spacing_mm: float = 150.0) -> WorldConfig:
    """A world with the robots on a grid far enough apart not to touch while calibrating."""
    return WorldConfig(
        robots=robots, seed=seed, formation={"kind": "grid", "spacing_mm": spacing_mm}
    )


def tag_backend(uids, tags, seed: int = 3, **options) -> SimBackend:
    """Physical robots with ``uids`` carrying ``tags``, tracked by their tags alone."""
    return SimBackend(
        spread_out(len(uids), seed),
        uids=[int(u) for u in uids],
        physical=True,
        tracked=True,
        tags=[int(t) for t in tags],
        roster=Roster.from_tags([int(t) for t in tags]),
        camera_fps=4.0,
        **options,
    )


def robot_backend(uids, seed: int = 3, spacing_mm: float = 200.0, **options) -> SimBackend:
    """Physical robots tracked by a roster of their uids (tag = uid)."""
    uids = [int(u) for u in uids]
    return SimBackend(
        spread_out(len(uids), seed, spacing_mm),
        uids=uids,
        physical=True,
        tracked=True,
        tags=uids,
        roster=Roster.from_tags(uids),
        **({"camera_fps": 4.0} | options),
    )


def broken(backend: SimBackend, row: int) -> None:
    """Make robot ``row`` one whose motors move it at no value (a truth tests may change)."""
    from sim_backend.world.motion import OFF_L, OFF_R

    backend.live.world.profiles[0, row, [OFF_L, OFF_R]] = 1000.0


def counting_cancel(after: int):
    """A cancel callable that turns true on its ``after``-th call."""
    calls = iter(range(1, 10**9))
    return lambda: next(calls) >= after


__all__ = [
    "broken",
    "counting_cancel",
    "robot_backend",
    "spread_out",
    "tag_backend",
    "true_figures",
]


def true_figures(backend: SimBackend) -> dict[str, np.ndarray]:
    """What every robot really does with the motor values in its EEPROM, by its hidden
    truths: pivot rates (deg/s), straight speed (mm/s) and drift (deg per 10 cm)."""
    from ohc_protocol import kilolib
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

    table = backend.live.world.profiles[0]
    eeprom = backend.live.swarm.eeprom
    values = np.stack(
        [eeprom[:, a] for a in kilolib.EEPROM_MOTOR_ADDRESSES.values()], axis=1
    ).astype(float)

    def effect(value, off, slope):
        e = (value - table[:, off]) / table[:, slope]
        return np.where((e >= BAND_LOW) & (e <= BAND_HIGH), e, 0.0)

    ticks = 31.0
    left = np.degrees(table[:, TURN_L] * effect(values[:, 0], OFF_L, SLOPE_L)) * ticks
    right = np.degrees(table[:, TURN_R] * effect(values[:, 1], OFF_R, SLOPE_R)) * ticks
    el, er = effect(values[:, 2], OFF_L, SLOPE_L), effect(values[:, 3], OFF_R, SLOPE_R)
    both = (el > 0) & (er > 0)
    e = (el + er) / 2
    speed = np.where(both, table[:, SPEED] * e * ticks, 0.0)
    drift = np.degrees(table[:, DRIFT] * e + table[:, STEER] * (el - er)) * ticks
    with np.errstate(all="ignore"):
        drift_10cm = np.where(both, drift / speed * 100.0, np.nan)
    return {
        "left_deg_s": left,
        "right_deg_s": right,
        "speed_mm_s": speed,
        "drift_deg_10cm": drift_10cm,
    }


def reach_of(backend: SimBackend, limit: int = 90) -> dict[str, np.ndarray]:
    """By the truths: the fastest pivot rates (deg/s) and straight speed (mm/s) each robot
    can reach with motor values up to ``limit`` (inside its motors' active band)."""
    from sim_backend.world.motion import (
        BAND_HIGH,
        OFF_L,
        OFF_R,
        SLOPE_L,
        SLOPE_R,
        SPEED,
        TURN_L,
        TURN_R,
    )

    table = backend.live.world.profiles[0]
    top_l = np.minimum(BAND_HIGH, (limit - table[:, OFF_L]) / table[:, SLOPE_L])
    top_r = np.minimum(BAND_HIGH, (limit - table[:, OFF_R]) / table[:, SLOPE_R])
    return {
        "left_deg_s": np.degrees(table[:, TURN_L] * top_l) * 31,
        "right_deg_s": np.degrees(table[:, TURN_R] * top_r) * 31,
        "speed_mm_s": table[:, SPEED] * (top_l + top_r) / 2 * 31,
    }

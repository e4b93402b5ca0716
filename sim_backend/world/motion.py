"""Motor response curves per robot and the pose update they cause (pivots about a rear leg).

Our rule: both motors active: the robot drives forward with its own speed and heading drift;
the drift has a part that grows with the motors' imbalance (``STEER``: the stronger left
motor turns it left), so a calibration that balances the pair can cancel the rest. One motor
active: it pivots about a rear leg; the left motor alone turns it left (CCW, about the left
leg), the right alone turns it right. A motor value v has effect e = (v - offset) / slope and
is active only inside the band [0.5, 2] (Kilombo's); rates scale with e. Kilombo's rule
(``advance_pose_kilombo``, see ``sim_backend.world.rules``): e = (v - offset) / 15 x gain in
the same band; straight at the robot's speed whatever e; the left motor alone turns it
clockwise about the right leg, the right motor alone counter-clockwise about the left leg
(Kilombo's source, mirrored against kilolib's naming); no drift, no steer. Profiles hold
rates per step: per tick for ours, scaled when a step is not one tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from scipy.special import ndtr

from sim_backend.world.config import TICKS_PER_SECOND, MotionConfig
from sim_backend.world.jit import NO_REFCOUNT
from sim_backend.world.rules import Rules

BAND_LOW, BAND_HIGH = 0.5, 2.0
KILOMBO_DIVISOR = 15.0  # Kilombo's motor effect: (value - offset) / 15 x gain
# Profile columns (per robot): motor offsets and slopes (Kilombo's rule: gains), pivot rates
# (rad/step at e = 1), straight speed (mm/step; ours at e = 1), heading drift while straight
# (rad/step at e = 1; none in Kilombo's rule) and the heading rate per unit of effect
# imbalance left - right while straight (rad/step; ours only).
OFF_L, OFF_R, SLOPE_L, SLOPE_R, TURN_L, TURN_R, SPEED, DRIFT, STEER = range(9)
N_PROFILE = 9
# Calibration columns: the values a robot's program uses for its motions.
CAL_TURN_LEFT, CAL_TURN_RIGHT, CAL_STRAIGHT_LEFT, CAL_STRAIGHT_RIGHT = range(4)

PRESETS: dict[str, dict[str, float]] = {
    # Kilombo as the thesis ran it: 7 mm/s, 180 degrees in 256 ticks at motor value 75.
    "thesis": dict(
        speed_mm_s=7.0,
        turn_deg_s=180.0 * TICKS_PER_SECOND / 256.0,
        speed_spread=0.0,
        turn_spread=0.0,
        offset_spread=0.0,
        slope_spread=0.0,
        drift_deg_s=0.0,
        offset=60.0,
        slope=15.0,
    ),
    # The real robot's nominal figures with robot-to-robot spread and drift.
    "kilobot": dict(
        speed_mm_s=10.0,
        turn_deg_s=45.0,
        speed_spread=0.15,
        turn_spread=0.15,
        offset_spread=2.0,
        slope_spread=0.1,
        drift_deg_s=2.0,
        offset=55.0,
        slope=15.0,
    ),
}


@dataclass(frozen=True)
class MotorProfiles:
    """Per-robot response curves, (runs, robots, 8) floats, and calibration values (…, 4) uint8."""

    table: np.ndarray
    calibration: np.ndarray
    pivot_radius_mm: float
    leg_angle_rad: float


def motion_figures(config: MotionConfig) -> dict[str, float]:
    """The preset's figures with the configuration's explicit overrides."""
    figures = dict(PRESETS[config.preset])
    for key in ("speed_mm_s", "turn_deg_s", "speed_spread", "turn_spread", "offset_spread"):
        value = getattr(config, key)
        if value is not None:
            figures[key] = value
    for key in ("slope_spread", "drift_deg_s"):
        value = getattr(config, key)
        if value is not None:
            figures[key] = value
    return figures


RATE_DRAWS = slice(4, 7)  # the draws of the pivot rates (left, right) and the speed


def uniform_draws(normal: np.ndarray) -> np.ndarray:
    """Standard normal draws mapped to uniform ones in [-1, 1] (through the normal CDF), so
    a uniform spread consumes the same random numbers as the normal one."""
    return 2.0 * ndtr(normal) - 1.0


def sample_profiles(
    config: MotionConfig, rngs: list[np.random.Generator], robots: int, rules: Rules
) -> MotorProfiles:
    """Draw every robot's response curves; run r uses ``rngs[r]`` (its set-up generator).

    Both rules draw the same numbers in the same order, so a switch of rule keeps the rest
    of a run's set-up (its message phases) unchanged."""
    f = motion_figures(config)
    draws = np.stack([rng.standard_normal((robots, 7)) for rng in rngs])
    drift = np.stack([rng.standard_normal(robots) for rng in rngs])
    if config.spread_shape == "uniform":
        draws[..., RATE_DRAWS] = uniform_draws(draws[..., RATE_DRAWS])
    if rules.motors == "kilombo":
        table, calibration = _kilombo_table(f, draws, rules.time_step_s or 1.0 / TICKS_PER_SECOND)
    else:
        table, calibration = _station_table(f, draws, drift, rules.ticks_per_step)
    return MotorProfiles(
        table=table,
        calibration=calibration,
        pivot_radius_mm=rules.pivot_radius_mm,
        leg_angle_rad=math.radians(config.leg_angle_deg),
    )


def _station_table(f, draws, drift, ticks_per_step):
    """Our response curves (rates per step) and each robot's own calibrated values."""
    table = np.empty((*draws.shape[:2], N_PROFILE))
    table[..., OFF_L] = f["offset"] + f["offset_spread"] * draws[..., 0]
    table[..., OFF_R] = f["offset"] + f["offset_spread"] * draws[..., 1]
    table[..., SLOPE_L] = f["slope"] * np.maximum(0.2, 1.0 + f["slope_spread"] * draws[..., 2])
    table[..., SLOPE_R] = f["slope"] * np.maximum(0.2, 1.0 + f["slope_spread"] * draws[..., 3])
    turn = math.radians(f["turn_deg_s"]) / TICKS_PER_SECOND
    table[..., TURN_L] = turn * np.maximum(0.0, 1.0 + f["turn_spread"] * draws[..., 4])
    table[..., TURN_R] = turn * np.maximum(0.0, 1.0 + f["turn_spread"] * draws[..., 5])
    speed = f["speed_mm_s"] / TICKS_PER_SECOND
    table[..., SPEED] = speed * np.maximum(0.0, 1.0 + f["speed_spread"] * draws[..., 6])
    drift_sd = math.radians(f["drift_deg_s"]) / TICKS_PER_SECOND
    table[..., DRIFT] = drift * drift_sd
    table[..., STEER] = 0.0  # the presets' robots do not steer by imbalance
    if ticks_per_step != 1.0:
        table[..., TURN_L:] *= ticks_per_step
    calibration = np.empty((*draws.shape[:2], 4), dtype=np.uint8)
    unit_left = np.clip(np.rint(table[..., OFF_L] + table[..., SLOPE_L]), 0, 255)
    unit_right = np.clip(np.rint(table[..., OFF_R] + table[..., SLOPE_R]), 0, 255)
    calibration[..., CAL_TURN_LEFT] = unit_left
    calibration[..., CAL_TURN_RIGHT] = unit_right
    calibration[..., CAL_STRAIGHT_LEFT] = unit_left
    calibration[..., CAL_STRAIGHT_RIGHT] = unit_right
    return table, calibration


def _kilombo_table(f, draws, step_s):
    """Kilombo's response curves (offsets, gains, rates per step of ``step_s`` seconds) and
    the nominal motor values (offset + 15) that every robot's program uses."""
    table = np.zeros((*draws.shape[:2], N_PROFILE))
    table[..., OFF_L] = f["offset"] + f["offset_spread"] * draws[..., 0]
    table[..., OFF_R] = f["offset"] + f["offset_spread"] * draws[..., 1]
    table[..., SLOPE_L] = 1.0 + f["slope_spread"] * draws[..., 2]
    table[..., SLOPE_R] = 1.0 + f["slope_spread"] * draws[..., 3]
    turn = math.radians(f["turn_deg_s"]) * step_s
    table[..., TURN_L] = turn * np.maximum(0.0, 1.0 + f["turn_spread"] * draws[..., 4])
    table[..., TURN_R] = turn * np.maximum(0.0, 1.0 + f["turn_spread"] * draws[..., 5])
    speed = f["speed_mm_s"] * step_s
    table[..., SPEED] = speed * np.maximum(0.0, 1.0 + f["speed_spread"] * draws[..., 6])
    nominal = np.clip(np.rint(f["offset"] + KILOMBO_DIVISOR), 0, 255)
    calibration = np.full((*draws.shape[:2], 4), nominal, dtype=np.uint8)
    return table, calibration


@numba.njit(cache=True, inline="always", error_model="numpy")
def motor_effect(value, offset, slope):
    """A motor's effect (0 when outside the active band)."""
    e = (value - offset) / slope
    if e < BAND_LOW or e > BAND_HIGH:
        return 0.0
    return e


@numba.njit(cache=True, inline="always", error_model="numpy")
def _rotate(c, s, angle):
    """(cos, sin) of a heading turned by ``angle``."""
    ca, sa = math.cos(angle), math.sin(angle)
    return c * ca - s * sa, s * ca + c * sa


@numba.njit(cache=True, inline="always", error_model="numpy")
def _pivot(x, y, th, c, s, dth, lx, ly, pivot_radius):
    """The pose after turning by ``dth`` about the leg at ``pivot_radius`` along the unit
    vector (lx, ly) from the centre; returns (x, y, th, c, s, moving=True)."""
    px = x + pivot_radius * lx
    py = y + pivot_radius * ly
    cd, sd = math.cos(dth), math.sin(dth)
    dx, dy = x - px, y - py
    nc, ns = c * cd - s * sd, s * cd + c * sd
    return px + cd * dx - sd * dy, py + sd * dx + cd * dy, th + dth, nc, ns, True


@numba.njit(**NO_REFCOUNT)
def advance_pose(x, y, th, c, s, left, right, prof, r, i, pivot_radius, cos_leg, sin_leg):
    """Robot i of run r after one tick with motors (left, right).

    ``c, s`` are the cosine and sine of the heading ``th`` (kept alongside it so that driving
    straight needs no trigonometry). Returns (x, y, th, c, s, moving).
    """
    el = motor_effect(left, prof[r, i, OFF_L], prof[r, i, SLOPE_L]) if left > 0 else 0.0
    er = motor_effect(right, prof[r, i, OFF_R], prof[r, i, SLOPE_R]) if right > 0 else 0.0
    if el > 0.0 and er > 0.0:
        e = 0.5 * (el + er)
        step = prof[r, i, SPEED] * e
        x += step * c
        y += step * s
        drift = prof[r, i, DRIFT] * e + prof[r, i, STEER] * (el - er)
        if drift != 0.0:
            th += drift
            c, s = _rotate(c, s, drift)
        return x, y, th, c, s, True
    if el > 0.0:
        dth = prof[r, i, TURN_L] * el
        lx, ly = c * cos_leg - s * sin_leg, s * cos_leg + c * sin_leg  # the left rear leg
    elif er > 0.0:
        dth = -prof[r, i, TURN_R] * er
        lx, ly = c * cos_leg + s * sin_leg, s * cos_leg - c * sin_leg  # the right rear leg
    else:
        return x, y, th, c, s, False
    return _pivot(x, y, th, c, s, dth, lx, ly, pivot_radius)


@numba.njit(cache=True, inline="always", error_model="numpy")
def kilombo_effect(value, offset, gain):
    """A motor's effect under Kilombo's rule (0 when off or outside the active band)."""
    if value <= 0:
        return 0.0
    e = (value - offset) / KILOMBO_DIVISOR * gain
    if e < BAND_LOW or e > BAND_HIGH:
        return 0.0
    return e


@numba.njit(**NO_REFCOUNT)
def advance_pose_kilombo(x, y, th, c, s, left, right, prof, r, i, pivot_radius, cos_leg, sin_leg):
    """Robot i of run r after one step under Kilombo's rule; returns (x, y, th, c, s, moving).

    The left motor alone pivots the robot clockwise about its right leg, the right motor
    alone counter-clockwise about its left leg, as Kilombo's source does."""
    el = kilombo_effect(left, prof[r, i, OFF_L], prof[r, i, SLOPE_L])
    er = kilombo_effect(right, prof[r, i, OFF_R], prof[r, i, SLOPE_R])
    if el > 0.0 and er > 0.0:
        step = prof[r, i, SPEED]
        return x + step * c, y + step * s, th, c, s, True
    if el > 0.0:
        dth = -prof[r, i, TURN_L] * el
        lx, ly = c * cos_leg + s * sin_leg, s * cos_leg - c * sin_leg  # the right rear leg
    elif er > 0.0:
        dth = prof[r, i, TURN_R] * er
        lx, ly = c * cos_leg - s * sin_leg, s * cos_leg + c * sin_leg  # the left rear leg
    else:
        return x, y, th, c, s, False
    return _pivot(x, y, th, c, s, dth, lx, ly, pivot_radius)

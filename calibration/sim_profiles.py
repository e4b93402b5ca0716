"""Simulated robots that move and communicate like measured ones: truths from robot profiles.

The simulator's physical robots (``sim_backend.virtual_lab.truths``) are made here from a
lab's profiles instead of drawn at random:

- motors: each pivot side's fitted line (rate = a + b * value) gives the world's motor
  offset (the value of zero rate), a slope putting the calibrated value at unit effect, and
  the pivot rate there; the straight speed and drift measured at the calibrated pair, and
  the fitted drift plane's slopes, give the speed, the drift and the steer by imbalance;
- IR: the fitted tables are the robot's measured response (readings against distance,
  extended past 98 mm along their last segment's decay), the message model's reception curve
  its reception (the lab's typical curve where a robot has none);
- EEPROM: the motor values and tables written, so programs start with them.

What a profile does not say (light sensor, battery) is typical: gain 1, no offset.
"""

from __future__ import annotations

import math

import numpy as np

from calibration.profiles import MotorProfile, RobotProfile
from ohc_protocol import kilolib
from ohc_protocol.ir_distance import table_distances_mm
from sim_backend.virtual_lab import eeprom as ee
from sim_backend.virtual_lab.swarm import Swarm
from sim_backend.virtual_lab.truths import (
    IR_GRID_MM,
    RECEPTION_MM,
    RECEPTION_P,
    PhysicalTruths,
)
from sim_backend.world.motion import (
    DRIFT,
    N_PROFILE,
    OFF_L,
    OFF_R,
    SLOPE_L,
    SLOPE_R,
    SPEED,
    STEER,
    TURN_L,
    TURN_R,
)

TICKS = float(kilolib.TICKS_PER_SECOND)
TYPICAL = {"offset": 55.0, "slope": 15.0, "turn_deg_s": 45.0, "speed_mm_s": 10.0}
LIGHT_NOISE = 2.0  # light units: a typical sensor's


def profiled_swarm(
    profiles: dict[int, RobotProfile], uids: list[int], seed: int
) -> tuple[Swarm, PhysicalTruths]:
    """Robots ``uids`` as their profiles describe them: a swarm whose EEPROMs hold their
    values and tables, and the truths they move and hear by."""
    swarm = Swarm(np.asarray(uids), np.random.default_rng(seed), 8.0)
    table = np.empty((len(uids), N_PROFILE))
    for row, uid in enumerate(uids):
        table[row] = motor_row(profiles[uid].motors if uid in profiles else None)
        _store(swarm, row, profiles.get(uid))
    swarm.start_program(np.ones(len(uids), bool))  # kilo_init: the values in effect
    n = len(uids)
    curves = [_reception(profiles.get(uid)) for uid in uids]
    responses = [_response(profiles.get(uid), swarm.eeprom[row]) for row, uid in enumerate(uids)]
    points = max(c[0].size for c in curves)
    reception_mm = np.stack([_padded(c[0], points, rising=True) for c in curves])
    reception_p = np.stack([_padded(c[1], points) for c in curves])
    truths = PhysicalTruths(
        motor_table=table,
        weak=np.zeros(n, bool),
        light_gain=np.ones(n),
        light_offset=np.zeros(n),
        light_noise=np.full(n, LIGHT_NOISE),
        reception_mm=reception_mm,
        reception_p=reception_p,
        ir_mm=IR_GRID_MM.copy(),
        ir_low=np.stack([r[0] for r in responses]),
        ir_high=np.stack([r[1] for r in responses]),
        battery_adc=np.full(n, 650, np.int16),
    )
    return swarm, truths


def message_curve(profile: RobotProfile | None) -> np.ndarray | None:
    """The robot's measured message model as curves (4, points): true distance (mm), reception,
    and the bias and spread (mm) of its distance estimate (the tables it holds, as measured),
    at the bins with a reception figure, then nothing heard 10 mm past the last; a bin
    without a bias or spread takes its nearest known one (0 where none is). None without a
    model of at least two bins."""
    model = None if profile is None or profile.distance is None else profile.distance.message_model
    if model is None:
        return None
    known = np.array([p is not None for p in model.reception])
    if known.sum() < 2:
        return None
    mm = np.asarray(model.distance_mm, float)[known]
    p = np.array([v for v in model.reception if v is not None])
    curves = [mm, p]
    for values in (model.bias_mm, model.spread_mm):
        figures = np.array([np.nan if v is None else v for v in values], float)[known]
        ok = np.isfinite(figures)
        curves.append(np.interp(mm, mm[ok], figures[ok]) if ok.any() else np.zeros(mm.size))
    table = np.stack(curves)
    end = table[:, -1:].copy()
    end[0], end[1] = mm[-1] + 10.0, 0.0
    return np.concatenate([table, end], axis=1)


def motor_row(motors: MotorProfile | None) -> np.ndarray:
    """The world's motor profile columns (``motion.OFF_L`` ...) for one robot."""
    row = np.zeros(N_PROFILE)
    sides = []
    for side, offset, slope, turn, value in (
        ("left", OFF_L, SLOPE_L, TURN_L, None if motors is None else motors.turn_left),
        ("right", OFF_R, SLOPE_R, TURN_R, None if motors is None else motors.turn_right),
    ):
        fit = None if motors is None else getattr(motors, side)
        off, slp, rate = _pivot(fit, value)
        row[offset], row[slope], row[turn] = off, slp, math.radians(rate) / TICKS
        sides.append((off, slp))
    row[SPEED] = TYPICAL["speed_mm_s"] / TICKS
    if motors is None or None in (motors.straight_left, motors.straight_right):
        return row
    (off_l, slope_l), (off_r, slope_r) = sides
    el = (motors.straight_left - off_l) / slope_l
    er = (motors.straight_right - off_r) / slope_r
    e = (el + er) / 2
    speed = motors.speed_mm_s
    if speed is None:
        g = motors.straight.speed
        speed = (
            None if None in g else g[0] + g[1] * motors.straight_left + g[2] * motors.straight_right
        )
    if speed is None or e <= 0:
        return row
    row[SPEED] = speed / TICKS / e
    d = motors.straight.drift
    steer = 0.0 if None in d else (d[1] * slope_l - d[2] * slope_r) / 2  # deg/s per effect
    drift_now = 0.0 if motors.drift_deg_10cm is None else motors.drift_deg_10cm * speed / 100
    row[STEER] = math.radians(steer) / TICKS
    row[DRIFT] = math.radians((drift_now - steer * (el - er)) / e) / TICKS
    return row


def _pivot(fit, value) -> tuple[float, float, float]:
    """(offset, slope, rate at unit effect) of one side from its fitted line, the world's
    active band (effect 0.5..2) starting where the robot was first seen to pivot and
    reaching the last value it pivoted at; typical where the profile has none."""
    typical = TYPICAL["offset"], TYPICAL["slope"], TYPICAL["turn_deg_s"]
    if fit is None or value is None or None in (fit.slope, fit.intercept, fit.low, fit.high):
        return typical
    if fit.slope <= 0:
        return typical
    offset = -fit.intercept / fit.slope  # the value of zero rate
    slope = max(2 * (fit.low - offset), (fit.high - offset) / 2)
    if slope <= 0:
        return typical
    return offset, slope, fit.slope * slope


def _store(swarm: Swarm, row: int, profile: RobotProfile | None) -> None:
    """The profile's motor values and tables in the robot's EEPROM."""
    if profile is None:
        return
    m = profile.motors
    if m is not None:
        values = (m.turn_left, m.turn_right, m.straight_left, m.straight_right)
        for value, address in zip(values, kilolib.EEPROM_MOTOR_ADDRESSES.values(), strict=True):
            if value is not None:
                swarm.eeprom[row, address] = value
    d = profile.distance
    if d is not None and d.ir_low is not None and d.ir_high is not None:
        ee.write_table(swarm.eeprom[row : row + 1], ee.IR_LOW, np.array([d.ir_low]))
        ee.write_table(swarm.eeprom[row : row + 1], ee.IR_HIGH, np.array([d.ir_high]))


def _reception(profile: RobotProfile | None) -> tuple[np.ndarray, np.ndarray]:
    """The robot's reception curve: its message model's bins (ending at 0), or the typical."""
    model = None if profile is None or profile.distance is None else profile.distance.message_model
    if model is None:
        return RECEPTION_MM.copy(), RECEPTION_P.copy()
    known = [
        (d, p) for d, p in zip(model.distance_mm, model.reception, strict=True) if p is not None
    ]
    if len(known) < 2:
        return RECEPTION_MM.copy(), RECEPTION_P.copy()
    mm = np.array([d for d, _ in known])
    p = np.array([v for _, v in known])
    return np.append(mm, mm[-1] + 10.0), np.append(p, 0.0)  # nobody hears past the last bin


def _response(profile: RobotProfile | None, eeprom: np.ndarray):
    """Mean (low, high) readings against IR_GRID_MM: the robot's tables, extended."""
    image = eeprom[None]
    low = ee.read_table(image, ee.IR_LOW)[0].astype(float)
    high = ee.read_table(image, ee.IR_HIGH)[0].astype(float)
    return _extended(low), _extended(high)


def _extended(table: np.ndarray) -> np.ndarray:
    """A table's readings at every IR_GRID_MM distance: linear between entries, past the
    last one decaying as between the last two."""
    at = table_distances_mm()
    inside = np.interp(IR_GRID_MM, at, table)
    last, before = max(table[-1], 1.0), max(table[-2], 1.0)
    decay = np.log(before / last) / (at[-1] - at[-2]) if before > last else 0.0
    beyond = last * np.exp(-decay * (IR_GRID_MM - at[-1]))
    return np.where(at[-1] < IR_GRID_MM, beyond, inside).clip(0, 1023)


def _padded(values: np.ndarray, points: int, rising: bool = False) -> np.ndarray:
    """``values`` continued up to ``points`` (curves of equal length): its last value again,
    or (``rising``) a millimetre further each time."""
    extra = np.arange(1, points - values.size + 1) if rising else np.zeros(points - values.size)
    return np.concatenate([values, values[-1] + extra])

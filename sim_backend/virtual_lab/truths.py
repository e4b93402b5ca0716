"""Hidden per-robot truths of the virtual lab's "physical" robots, drawn from a seed.

What makes each virtual robot its own: how its motors respond (offsets, slopes, per-side
pivot rates, straight speed, heading drift; one or two weak robots; faults a test injects,
``impaired``), how its light sensor
reads (gain, offset, noise), how it hears IR (reception falling off with distance, the bias
and scale of its distance estimates) and its battery level. The station never reads them;
tests may.

Reception: a message at true distance d (mm, centre to centre) is heard with probability
``reception(d / range_scale)``, interpolated in ``RECEPTION_MM`` / ``RECEPTION_P``: rates
measured on real Kilobots (about 0.96 at 50 mm, 0.92 at 100 mm, 0.78 at 141 mm, none beyond
about 150 mm). A heard message's distance estimate is
``33 + distance_scale * (d - 33) + distance_bias_mm + N(0, DISTANCE_NOISE_MM)``, never below 33.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim_backend.world.config import TICKS_PER_SECOND
from sim_backend.world.motion import (
    DRIFT,
    N_PROFILE,
    OFF_L,
    OFF_R,
    SLOPE_L,
    SLOPE_R,
    SPEED,
    TURN_L,
    TURN_R,
)

RECEPTION_MM = np.array([0.0, 33.0, 50.0, 100.0, 141.0, 150.0, 160.0])
RECEPTION_P = np.array([0.97, 0.97, 0.96, 0.92, 0.78, 0.05, 0.0])
IR_RANGE_MM = 165.0  # no robot hears beyond this (the largest range_scale times 160 mm)
DISTANCE_NOISE_MM = 2.0
MIN_DISTANCE_MM = 33

SPEED_MM_S = 10.0  # nominal straight speed at unit effect
TURN_DEG_S = 45.0  # nominal pivot rate at unit effect
SLOPE = 15.0  # motor value per unit effect
SPREAD = (0.1, 0.75, 1.25)  # relative sd of speed and pivot rates, and their clip range
WEAK_FACTOR = (0.3, 0.55)  # a weak robot's share of its speed and pivot rates (below any other)


@dataclass(frozen=True)
class PhysicalTruths:
    """Per-robot truths, arrays of shape (robots,) unless noted; rates per kilo_tick."""

    motor_table: np.ndarray  # (robots, 8): the world's profile columns (motion.OFF_L ...)
    weak: np.ndarray  # bool: robots with a worn motor pair (slower in every motion)
    light_gain: np.ndarray  # reading = gain * true light + offset + N(0, noise)
    light_offset: np.ndarray  # light units
    light_noise: np.ndarray  # sd, light units
    range_scale: np.ndarray  # the reception curve stretched by this factor
    distance_scale: np.ndarray  # estimate_distance() slope against the true distance
    distance_bias_mm: np.ndarray  # and its offset
    battery_adc: np.ndarray  # int16 battery reading (ADC counts, about 547 at 3.2 V, 716 at 4.2 V)

    @property
    def robots(self) -> int:
        """How many robots these truths describe."""
        return int(self.weak.size)

    @property
    def straight_mm_s(self) -> np.ndarray:
        """Straight speed at unit effect, mm/s."""
        return self.motor_table[:, SPEED] * TICKS_PER_SECOND

    def reception(self, distance_mm: np.ndarray, receiver: np.ndarray) -> np.ndarray:
        """Probability that robot ``receiver`` hears a message from ``distance_mm`` away."""
        scaled = np.asarray(distance_mm, float) / self.range_scale[receiver]
        return np.interp(scaled, RECEPTION_MM, RECEPTION_P, right=0.0)


def draw_truths(factory_motors: np.ndarray, seed: int) -> PhysicalTruths:
    """Truths for robots whose factory calibration left ``factory_motors`` (robots, 4) in EEPROM.

    The factory rig tuned each motor so that the midpoint of its turn value and its straight
    value (a few units lower) gives about unit effect, give or take the rig's error (5 %): a
    robot then pivots a little above unit effect and drives straight a little below it, and
    both lie inside the motors' active band, as on real robots.
    """
    values = np.asarray(factory_motors, float)
    n = values.shape[0]
    rng = np.random.default_rng([int(seed), 0x7E57])
    table = np.empty((n, N_PROFILE))
    slopes = SLOPE * rng.uniform(0.9, 1.1, (n, 2))
    rig_effect = rng.normal(1.0, 0.05, (n, 2))
    middle = (values[:, 0:2] + values[:, 2:4]) / 2  # (turn + straight) / 2, per side
    table[:, SLOPE_L], table[:, SLOPE_R] = slopes[:, 0], slopes[:, 1]
    table[:, OFF_L] = middle[:, 0] - slopes[:, 0] * rig_effect[:, 0]
    table[:, OFF_R] = middle[:, 1] - slopes[:, 1] * rig_effect[:, 1]
    turn = math.radians(TURN_DEG_S) / TICKS_PER_SECOND
    table[:, TURN_L] = turn * _spread(rng, n)
    table[:, TURN_R] = turn * _spread(rng, n)
    table[:, SPEED] = SPEED_MM_S / TICKS_PER_SECOND * _spread(rng, n)
    table[:, DRIFT] = math.radians(3.0) / TICKS_PER_SECOND * rng.standard_normal(n)
    weak = np.zeros(n, bool)
    weak[rng.choice(n, size=min(n, 1 + int(n >= 20)), replace=False)] = True
    factor = rng.uniform(*WEAK_FACTOR, n)
    for column in (TURN_L, TURN_R, SPEED):
        table[weak, column] *= factor[weak]
    return PhysicalTruths(
        motor_table=table,
        weak=weak,
        light_gain=rng.normal(1.0, 0.05, n),
        light_offset=rng.normal(0.0, 8.0, n),
        light_noise=rng.uniform(1.0, 4.0, n),
        range_scale=rng.normal(1.0, 0.03, n).clip(0.9, 1.03),
        distance_scale=rng.normal(1.0, 0.05, n),
        distance_bias_mm=rng.normal(0.0, 3.0, n),
        battery_adc=rng.integers(600, 717, n).astype(np.int16),
    )


def impaired(table: np.ndarray, rows: np.ndarray, shares: np.ndarray) -> np.ndarray:
    """A copy of the motor table (robots, 8) whose robots ``rows`` keep only ``shares`` of their
    straight speed and pivot rates: an injected fault (0: dead motors, 0.5: half speed)."""
    out = np.array(table, dtype=float)
    rows = np.asarray(rows, dtype=np.int64)
    for column in (TURN_L, TURN_R, SPEED):
        out[rows, column] *= np.asarray(shares, dtype=float)
    return out


def _spread(rng: np.random.Generator, n: int) -> np.ndarray:
    """Per-robot factors about 1 (relative sd ``SPREAD[0]``, clipped to ``SPREAD[1:]``)."""
    sd, low, high = SPREAD
    return rng.normal(1.0, sd, n).clip(low, high)

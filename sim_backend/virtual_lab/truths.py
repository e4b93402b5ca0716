"""Hidden per-robot truths of the virtual lab's "physical" robots, drawn from a seed.

What makes each virtual robot its own: how its motors respond (offsets, slopes, per-side
pivot rates, straight speed, heading drift and how the motors' imbalance steers it, so that
a balanced straight pair cancels the drift; one or two weak robots; faults a test injects,
``impaired``), how its light sensor
reads (gain, offset, noise), how it hears IR (reception falling off with distance, the bias
and scale of its distance estimates) and its battery level. The station never reads them;
tests may.

Reception: a message at true distance d (mm, centre to centre) is heard with the receiver's
probability at d, linear between the points of its curve (``reception_mm``,
``reception_p``): here the rates measured on real Kilobots (``RECEPTION_MM`` /
``RECEPTION_P``: about 0.96 at 50 mm, 0.92 at 100 mm, 0.78 at 141 mm, none beyond about
150 mm) stretched by a per-robot factor. A heard message gives the receiver two raw readings
that fall with distance by its own IR response (its hidden "tables", sampled every
millimetre in ``ir_low`` / ``ir_high`` at ``ir_mm``): high gain ``g_h exp(-(d - 33) / l_h)``,
low gain ``g_l exp(-(d - 33) / l_l) + IR_LOW_FLOOR``, each with Gaussian noise of
``IR_NOISE`` counts and clipped to 0..1023; kilolib's estimate_distance turns them into
millimetres with the distance tables in the robot's EEPROM, which the factory made for a
typical robot, not this one, until ``calibrate distance`` writes its own. Truths can also be
made from measured robot profiles (``calibration.sim_profiles``): the same fields, measured.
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
    STEER,
    TURN_L,
    TURN_R,
)

RECEPTION_MM = np.array([0.0, 33.0, 50.0, 100.0, 141.0, 150.0, 160.0])
RECEPTION_P = np.array([0.97, 0.97, 0.96, 0.92, 0.78, 0.05, 0.0])
MIN_DISTANCE_MM = 33
# Raw IR readings (ADC counts): the factory tables' shape (eeprom.factory_eeproms), robot by
# robot a little off it.
IR_HIGH = (1000.0, 28.7)  # high-gain reading at 33 mm and its decay length (mm)
IR_LOW = (700.0, 22.4)  # low-gain reading above the floor at 33 mm, decay length (mm)
IR_LOW_FLOOR = 20.0
IR_SPREAD = (0.12, 0.08)  # relative spread of the robots' gains and decay lengths (uniform)
IR_NOISE = 3.0  # sd of a reading, counts
IR_GRID_MM = np.arange(float(MIN_DISTANCE_MM), 221.0)  # where the IR responses are sampled

SPEED_MM_S = 10.0  # nominal straight speed at unit effect
TURN_DEG_S = 45.0  # nominal pivot rate at unit effect
SLOPE = 20.0  # motor value per unit effect
DRIFT_DEG_S = (0.3, 0.75)  # sd and bound of the heading drift while straight, deg/s at e = 1
STEER_DEG_S = (2.0, 0.2)  # heading rate per unit effect imbalance, deg/s, and its spread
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
    reception_mm: np.ndarray  # (robots, P) rising distances of each robot's reception curve
    reception_p: np.ndarray  # (robots, P) probability of hearing a message there (0 at the end)
    ir_mm: np.ndarray  # (Q,) distances the IR responses are sampled at
    ir_low: np.ndarray  # (robots, Q) mean low-gain reading there (counts)
    ir_high: np.ndarray  # (robots, Q) mean high-gain reading there
    battery_adc: np.ndarray  # int16 battery reading (ADC counts, about 547 at 3.2 V, 716 at 4.2 V)

    @property
    def robots(self) -> int:
        """How many robots these truths describe."""
        return int(self.weak.size)

    @property
    def straight_mm_s(self) -> np.ndarray:
        """Straight speed at unit effect, mm/s."""
        return self.motor_table[:, SPEED] * TICKS_PER_SECOND

    @property
    def range_mm(self) -> float:
        """No robot hears a message from farther than this (mm)."""
        return float(self.reception_mm[:, -1].max())

    def reception(self, distance_mm: np.ndarray, receiver: np.ndarray) -> np.ndarray:
        """Probability that robot ``receiver`` hears a message from ``distance_mm`` away."""
        d = np.asarray(distance_mm, float)
        xp, fp = self.reception_mm[receiver], self.reception_p[receiver]
        d, xp, fp = np.broadcast_arrays(d[..., None], xp, fp)
        upper = np.clip((d > xp).sum(axis=-1), 1, xp.shape[-1] - 1)[..., None]
        x0, x1 = np.take_along_axis(xp, upper - 1, -1), np.take_along_axis(xp, upper, -1)
        f0, f1 = np.take_along_axis(fp, upper - 1, -1), np.take_along_axis(fp, upper, -1)
        share = np.clip((d[..., :1] - x0) / (x1 - x0), 0.0, 1.0)
        p = (f0 + share * (f1 - f0))[..., 0]
        return np.where(d[..., 0] >= xp[..., -1], fp[..., -1], p)

    def readings(self, distance_mm: np.ndarray, receiver: np.ndarray):
        """Mean raw (low-gain, high-gain) readings robot ``receiver`` gets from ``distance_mm``
        away (no noise, clipped to 0..1023)."""
        d = np.clip(np.asarray(distance_mm, float), self.ir_mm[0], self.ir_mm[-1])
        upper = np.searchsorted(self.ir_mm, d).clip(1, self.ir_mm.size - 1)
        share = (d - self.ir_mm[upper - 1]) / (self.ir_mm[upper] - self.ir_mm[upper - 1])
        out = []
        for table in (self.ir_low, self.ir_high):
            lo, hi = table[receiver, upper - 1], table[receiver, upper]
            out.append(np.clip(lo + share * (hi - lo), 0, 1023))
        return out[0], out[1]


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
    drift_sd, drift_max = DRIFT_DEG_S
    drift = (drift_sd * rng.standard_normal(n)).clip(-drift_max, drift_max)
    table[:, DRIFT] = np.radians(drift) / TICKS_PER_SECOND
    steer, steer_spread = STEER_DEG_S
    steer_factor = rng.uniform(1 - steer_spread, 1 + steer_spread, n)
    table[:, STEER] = math.radians(steer) / TICKS_PER_SECOND * steer_factor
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
        **_reception_curves(rng.normal(1.0, 0.03, n).clip(0.9, 1.03)),
        **_ir_responses(rng, n),
        battery_adc=rng.integers(600, 717, n).astype(np.int16),
    )


def _reception_curves(range_scale: np.ndarray) -> dict[str, np.ndarray]:
    """The measured reception curve stretched by each robot's ``range_scale``."""
    return {
        "reception_mm": RECEPTION_MM[None, :] * range_scale[:, None],
        "reception_p": np.broadcast_to(RECEPTION_P, (range_scale.size, RECEPTION_P.size)).copy(),
    }


def _ir_responses(rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    """Each robot's mean readings against distance: the factory shape, a little off."""
    spread = lambda k: rng.uniform(1 - IR_SPREAD[k], 1 + IR_SPREAD[k], n)[:, None]  # noqa: E731
    beyond = IR_GRID_MM[None, :] - MIN_DISTANCE_MM
    high = IR_HIGH[0] * spread(0) * np.exp(-beyond / (IR_HIGH[1] * spread(1)))
    low = IR_LOW[0] * spread(0) * np.exp(-beyond / (IR_LOW[1] * spread(1))) + IR_LOW_FLOOR
    return {
        "ir_mm": IR_GRID_MM.copy(),
        "ir_low": np.clip(low, 0, 1023),
        "ir_high": np.clip(high, 0, 1023),
    }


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

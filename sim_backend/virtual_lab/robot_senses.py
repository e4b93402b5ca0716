"""The layer between the world's sensing and the robots' programs: each robot's own senses.

The physical world senses ideally (exact light at the sensor, every message within range
with its true distance); ``Senses.apply`` turns that into what each robot's hardware reports,
by its hidden truths: its light-sensor gain, offset and noise, and its IR reception (messages
lost by the reception curve; the raw low- and high-gain readings of those heard, by the
receiver's IR response) and, from the readings, kilolib's estimate_distance with the
distance tables the robot runs with (read from its EEPROM when its program started).
Arrays are (runs, robots, ...) with runs = 1, as the world holds them. One compiled pass per
tick, drawing from its own random stream (``sim_backend.world.rng``), so a seed gives the
same readings every time.
"""

from __future__ import annotations

import numba
import numpy as np

from ohc_protocol.ir_distance import estimate_distance
from sim_backend.controllers.interface import Sensing
from sim_backend.world.light import LIGHT_MAX
from sim_backend.world.rng import kernel_states, normal, uniform

from .truths import (
    IR_NOISE,
    PhysicalTruths,
)

SENSES_STREAM = 0x5E45E5  # the run index of the senses' random stream (distinct from the world's)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _curve(x, xs, ys):
    """``ys`` at ``x``, linear between the points ``xs`` (rising); the end values outside."""
    if x <= xs[0]:
        return ys[0]
    for k in range(1, xs.size):
        if x < xs[k]:
            share = (x - xs[k - 1]) / (xs[k] - xs[k - 1])
            return ys[k - 1] + share * (ys[k] - ys[k - 1])
    return ys[-1]


@numba.njit(cache=True, inline="always", error_model="numpy")
def _reading(value):
    """A reading as the ADC gives it: a whole count in 0..1023."""
    return 0 if value <= 0.0 else (LIGHT_MAX if value >= LIGHT_MAX else int(value))


@numba.njit(cache=True, error_model="numpy")
def _sense(light, count, data, types, dist, low, high, gain, offset, noise_sd, curve_mm, curve_p, ir_mm, ir_low, ir_high, states):  # fmt: skip
    """Robot by robot (run 0): read the light, drop unheard messages, read the IR levels."""
    n, slots = dist.shape[1], dist.shape[2]
    for i in range(n):
        value = gain[i] * light[0, i] + offset[i] + noise_sd[i] * normal(states, 0)
        light[0, i] = _reading(value)
        kept = 0
        for k in range(min(count[0, i], slots)):
            d = float(dist[0, i, k])
            if uniform(states, 0) >= _curve(d, curve_mm[i], curve_p[i]):
                continue
            h = _curve(d, ir_mm, ir_high[i]) + IR_NOISE * normal(states, 0)
            lo = _curve(d, ir_mm, ir_low[i]) + IR_NOISE * normal(states, 0)
            if kept != k:
                for b in range(data.shape[3]):
                    data[0, i, kept, b] = data[0, i, k, b]
                types[0, i, kept] = types[0, i, k]
            high[0, i, kept] = _reading(h)
            low[0, i, kept] = _reading(lo)
            kept += 1
        count[0, i] = kept


class Senses:
    """Each robot's light sensor and IR receiver, by its truths, with a seeded random stream."""

    def __init__(self, truths: PhysicalTruths, seed: int) -> None:
        self.truths = truths
        self._states = kernel_states(seed, SENSES_STREAM, 1)

    def apply(self, sensing: Sensing, low_tables: np.ndarray, high_tables: np.ndarray) -> Sensing:
        """What the robots' sensors report, from the world's ideal ``sensing`` (true distances,
        its arrays written in place: the world hands each tick's sensing over as copies), with
        distance estimates from each robot's tables (robots, 14) in use."""
        t = self.truths
        low = np.zeros(sensing.inbox_distance.shape, np.int16)
        high = np.zeros(sensing.inbox_distance.shape, np.int16)
        _sense(
            sensing.light, sensing.inbox_count, sensing.inbox_data, sensing.inbox_type,
            sensing.inbox_distance, low, high, t.light_gain, t.light_offset, t.light_noise,
            t.reception_mm, t.reception_p, t.ir_mm, t.ir_low, t.ir_high, self._states,
        )  # fmt: skip
        estimate = estimate_distance(low, high, low_tables[None], high_tables[None])
        heard = np.arange(low.shape[-1]) < sensing.inbox_count[..., None]
        sensing.inbox_distance[:] = np.where(heard, estimate, 0)
        return Sensing(
            light=sensing.light,
            inbox_count=sensing.inbox_count,
            inbox_data=sensing.inbox_data,
            inbox_type=sensing.inbox_type,
            inbox_distance=sensing.inbox_distance,
            inbox_low_gain=low,
            inbox_high_gain=high,
        )

"""The layer between the world's sensing and the robots' programs: each robot's own senses.

The physical world senses ideally (exact light at the sensor, every message within range
with its true distance); ``Senses.apply`` turns that into what each robot's hardware reports,
by its hidden truths: its light-sensor gain, offset and noise, and its IR reception (messages
lost by the reception curve, distance estimates biased and scaled). Arrays are (runs, robots,
...) with runs = 1, as the world holds them. One compiled pass per tick, drawing from its own
random stream (``sim_backend.world.rng``), so a seed gives the same readings every time.
"""

from __future__ import annotations

import math

import numba

from sim_backend.controllers.interface import Sensing
from sim_backend.world.light import LIGHT_MAX
from sim_backend.world.rng import kernel_states, normal, uniform

from .truths import (
    DISTANCE_NOISE_MM,
    MIN_DISTANCE_MM,
    RECEPTION_MM,
    RECEPTION_P,
    PhysicalTruths,
)

SENSES_STREAM = 0x5E45E5  # the run index of the senses' random stream (distinct from the world's)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _reception(distance, curve_mm, curve_p):
    """The reception curve at ``distance`` (mm): linear between its points, 0 beyond the last."""
    if distance >= curve_mm[-1]:
        return 0.0
    for k in range(1, curve_mm.size):
        if distance < curve_mm[k]:
            share = (distance - curve_mm[k - 1]) / (curve_mm[k] - curve_mm[k - 1])
            return curve_p[k - 1] + share * (curve_p[k] - curve_p[k - 1])
    return curve_p[-1]


@numba.njit(cache=True, error_model="numpy")
def _sense(light, count, data, types, dist, gain, offset, noise_sd, range_scale, d_scale, d_bias, curve_mm, curve_p, noise_mm, states):  # fmt: skip
    """Robot by robot (run 0): read the light, drop unheard messages, estimate distances."""
    n, slots = dist.shape[1], dist.shape[2]
    for i in range(n):
        value = gain[i] * light[0, i] + offset[i] + noise_sd[i] * normal(states, 0)
        light[0, i] = 0 if value <= 0.0 else (LIGHT_MAX if value >= LIGHT_MAX else int(value))
        kept = 0
        for k in range(min(count[0, i], slots)):
            d = float(dist[0, i, k])
            if uniform(states, 0) >= _reception(d / range_scale[i], curve_mm, curve_p):
                continue
            estimate = MIN_DISTANCE_MM + d_scale[i] * (d - MIN_DISTANCE_MM) + d_bias[i]
            estimate += noise_mm * normal(states, 0)
            if kept != k:
                for b in range(data.shape[3]):
                    data[0, i, kept, b] = data[0, i, k, b]
                types[0, i, kept] = types[0, i, k]
            dist[0, i, kept] = max(MIN_DISTANCE_MM, math.floor(estimate))
            kept += 1
        count[0, i] = kept


class Senses:
    """Each robot's light sensor and IR receiver, by its truths, with a seeded random stream."""

    def __init__(self, truths: PhysicalTruths, seed: int) -> None:
        self.truths = truths
        self._states = kernel_states(seed, SENSES_STREAM, 1)

    def apply(self, sensing: Sensing) -> Sensing:
        """What the robots' sensors report, from the world's ideal ``sensing`` (true distances),
        written into its arrays (the world hands each tick's sensing over as copies)."""
        t = self.truths
        _sense(
            sensing.light, sensing.inbox_count, sensing.inbox_data, sensing.inbox_type,
            sensing.inbox_distance, t.light_gain, t.light_offset, t.light_noise, t.range_scale,
            t.distance_scale, t.distance_bias_mm, RECEPTION_MM, RECEPTION_P, DISTANCE_NOISE_MM,
            self._states,
        )  # fmt: skip
        return sensing

"""Stored bests under noise: reading a swarm, keeping a better position, finding the lowest.

Each stored best keeps its true fitness (for the metrics) and the reading taken when it was
stored. In re-evaluate mode (the thesis) a comparison reads the stored best afresh with new
noise; in cache mode it uses the stored reading.
"""

from __future__ import annotations

import numba
import numpy as np

from sim_backend.pso.functions import fitness_point
from sim_backend.pso.noise import noisy_reading


@numba.njit(cache=True, inline="always", error_model="numpy")
def read_swarm(code, positions, scale, phase, sigma, z, out_true, out_read) -> None:
    """True fitness and one noisy reading (draws z[i]) of every particle (positions (particles, d))."""
    for i in range(positions.shape[0]):
        out_true[i] = fitness_point(code, positions, i, scale, phase)
        out_read[i] = noisy_reading(out_true[i], sigma, z[i])


@numba.njit(cache=True, inline="always", error_model="numpy")
def keep_if_better(
    positions, i, true_fitness, reading, best, best_true, best_read, sigma, reevaluate, z
) -> None:
    """Store positions[i] as best i when its reading beats best i's (read afresh with draw z,
    or stored)."""
    stored = noisy_reading(best_true[i], sigma, z) if reevaluate else best_read[i]
    if reading < stored:
        for k in range(positions.shape[1]):
            best[i, k] = positions[i, k]
        best_true[i] = true_fitness
        best_read[i] = reading


@numba.njit(cache=True, inline="always", error_model="numpy")
def lowest_reading(best_true, best_read, sigma, reevaluate, z) -> tuple[int, float]:
    """Index and reading of the stored best that reads lowest, as a robot would choose
    (fresh readings with draws z[i], or the stored ones)."""
    lowest, lowest_read = 0, np.inf
    for i in range(best_true.shape[0]):
        reading = noisy_reading(best_true[i], sigma, z[i]) if reevaluate else best_read[i]
        if reading < lowest_read:
            lowest, lowest_read = i, reading
    return lowest, lowest_read

"""The study's measurement noise: Gaussian noise on the square root of the fitness.

f~(x) = (sqrt(f(x)) + sigma N(0, 1))^2, fresh at every evaluation. A fitness of 0 still reads
sigma^2 chi^2_1 on average, so a noisy swarm can never be sure it sits on the optimum.
``noisy_reading`` is the compiled one-value form the swarm kernels use; ``noisy_fitness`` the
array form. Both draw the same normals from a numpy Generator, so they agree value for value.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def noisy_reading(true_fitness: float, sigma: float, rng: np.random.Generator) -> float:
    """One fresh noisy reading of a true fitness (no draw when sigma is 0)."""
    if sigma == 0.0:
        return true_fitness
    root = np.sqrt(true_fitness) + sigma * rng.standard_normal()
    return root * root


def noisy_fitness(true_fitness: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """One fresh noisy reading of each true fitness value (no draws when sigma is 0)."""
    true_fitness = np.asarray(true_fitness, dtype=float)
    if sigma == 0.0:
        return true_fitness.copy()
    root = np.sqrt(true_fitness) + sigma * rng.standard_normal(true_fitness.shape)
    return root * root

"""The study's measurement noise: Gaussian noise on the square root of the fitness.

f~(x) = (sqrt(f(x)) + sigma N(0, 1))^2, fresh at every evaluation. A fitness of 0 still reads
sigma^2 chi^2_1 on average, so a noisy swarm can never be sure it sits on the optimum.
``noisy_reading`` is the compiled one-value form the swarm kernels use, given its standard
normal draw; ``noisy_fitness`` the array form, drawing from a numpy Generator.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, inline="always", error_model="numpy")
def noisy_reading(true_fitness: float, sigma: float, z: float) -> float:
    """The noisy reading of a true fitness for the standard normal draw ``z``."""
    if sigma == 0.0:
        return true_fitness
    root = np.sqrt(true_fitness) + sigma * z
    return root * root


# Slots of a kernel's pre-drawn normals, shaped (runs, iterations + 1, SLOTS, particles).
X_SLOT = 0  # the reading of a particle's new position
P_SLOT = 1  # a fresh reading of its personal best
N_SLOT = 2  # a fresh reading of its neighbourhood best (NPSO) / of g (PSO, particle 0)
LOW_SLOT = 3  # the readings that choose the lowest stored best
SLOTS = 4


def kernel_draws(
    runs: int, iterations: int, particles: int, sigma: float, rng: np.random.Generator
) -> np.ndarray:
    """The standard normal draws a swarm kernel reads its fixed readings with (zeros if no noise)."""
    shape = (runs, iterations + 1, SLOTS, particles)
    return rng.standard_normal(shape) if sigma > 0.0 else np.zeros(shape)


def noisy_fitness(true_fitness: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """One fresh noisy reading of each true fitness value (no draws when sigma is 0)."""
    true_fitness = np.asarray(true_fitness, dtype=float)
    if sigma == 0.0:
        return true_fitness.copy()
    root = np.sqrt(true_fitness) + sigma * rng.standard_normal(true_fitness.shape)
    return root * root

"""Particle initialisation and the velocity/position update shared by PSO and NPSO."""

from __future__ import annotations

import numba
import numpy as np

from sim_backend.pso.functions import Problem
from sim_backend.pso.params import SwarmParams


def initial_swarm(
    problem: Problem, runs: int, particles: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Positions uniform in the box and velocities uniform in [-W, W] (W the box width per axis).

    Both shaped (runs, particles, d), search units.
    """
    shape = (runs, particles, problem.dims)
    width = problem.upper - problem.lower
    positions = rng.uniform(problem.lower, problem.upper, shape)
    velocities = rng.uniform(-width, width, shape)
    return positions, velocities


def random_pulls(runs: int, params: SwarmParams, dims: int, rng: np.random.Generator) -> np.ndarray:
    """r1 and r2 of every run, iteration, particle and dimension: (runs, T, particles, 2, d)."""
    return rng.random((runs, params.iterations, params.particles, 2, dims))


def inertia_weights(params: SwarmParams) -> np.ndarray:
    """The inertia weight of every iteration 1..iterations (index 0 unused)."""
    return np.array([0.0] + [params.inertia_at(i) for i in range(1, params.iterations + 1)])


@numba.njit(cache=True, inline="always")
def move_particle(
    x: np.ndarray,
    v: np.ndarray,
    personal: np.ndarray,
    social: np.ndarray,
    inertia: float,
    cognitive: float,
    social_weight: float,
    lower: np.ndarray,
    upper: np.ndarray,
    pulls: np.ndarray,
) -> None:
    """One PSO step of one particle, in place.

    v <- w v + C1 r1 (p - x) + C2 r2 (s - x) with r1 = pulls[0], r2 = pulls[1] uniform per
    dimension, then x <- x + v clamped to the box per coordinate (velocity left as is).
    """
    for k in range(x.shape[0]):
        r1 = pulls[0, k]
        r2 = pulls[1, k]
        v[k] = (
            inertia * v[k]
            + cognitive * r1 * (personal[k] - x[k])
            + social_weight * r2 * (social[k] - x[k])
        )
        x[k] = min(max(x[k] + v[k], lower[k]), upper[k])

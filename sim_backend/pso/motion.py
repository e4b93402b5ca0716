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


@numba.njit(cache=True, inline="always", error_model="numpy")
def move_particle(
    x: np.ndarray,
    v: np.ndarray,
    i: int,
    personal: np.ndarray,
    social: np.ndarray,
    social_row: int,
    inertia: float,
    cognitive: float,
    social_weight: float,
    lower: np.ndarray,
    upper: np.ndarray,
    pulls: np.ndarray,
    iteration: int,
) -> None:
    """One PSO step of particle i, in place (x, v, personal: (particles, d) of one run).

    v <- w v + C1 r1 (p - x) + C2 r2 (s - x), s = social[social_row] (g or n_i), with r1, r2
    = pulls[iteration - 1, i] (uniform per dimension); then x <- x + v clamped to the box per
    coordinate (velocity left as is).
    """
    for k in range(x.shape[1]):
        r1 = pulls[iteration - 1, i, 0, k]
        r2 = pulls[iteration - 1, i, 1, k]
        velocity = (
            inertia * v[i, k]
            + cognitive * r1 * (personal[i, k] - x[i, k])
            + social_weight * r2 * (social[social_row, k] - x[i, k])
        )
        v[i, k] = velocity
        x[i, k] = min(max(x[i, k] + velocity, lower[k]), upper[k])

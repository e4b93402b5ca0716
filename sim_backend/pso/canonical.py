"""Canonical (global-best) PSO under measurement noise, compiled across runs."""

from __future__ import annotations

import numba
import numpy as np

from sim_backend.pso.driver import run_swarms
from sim_backend.pso.functions import Problem, fitness_point
from sim_backend.pso.motion import move_particle
from sim_backend.pso.noise import noisy_reading
from sim_backend.pso.params import SwarmParams, SwarmTrace


def run_pso(
    problem: Problem,
    params: SwarmParams,
    runs: int,
    rng: np.random.Generator,
    threads: int | None = None,
) -> SwarmTrace:
    """Run ``runs`` independent global-best swarms; the reported best is g (``threads``: wall time only)."""
    return run_swarms(_pso_kernel, problem, params, runs, rng, threads)


@numba.njit(cache=True, nogil=True)
def _pso_kernel(
    code, scale, phase, lower, upper, radius, x, v, pulls, inertia, c1, c2, sigma, reevaluate, rng
):
    """Every run's swarm from its initial positions x and velocities v (runs, particles, d).

    ``radius`` is unused (one shared best); it keeps the driver's single kernel signature.
    Each stored best keeps its true fitness (for the metrics) and the reading taken when it
    was stored (used for comparisons in cache mode; re-evaluate mode reads afresh instead).
    Returns g (runs, d) and the true fitness of g at iterations 0..T (runs, T + 1).
    """
    runs, count, dims = x.shape
    iterations = inertia.shape[0] - 1
    g_out = np.empty((runs, dims))
    progression = np.empty((runs, iterations + 1))
    p = x.copy()
    p_true = np.empty(count)
    p_read = np.empty(count)
    for run in range(runs):
        for i in range(count):
            p_true[i] = fitness_point(code, x[run, i], scale, phase)
            p_read[i] = noisy_reading(p_true[i], sigma, rng)
        first = np.argmin(p_read)
        g = p[run, first].copy()
        g_true, g_read = p_true[first], p_read[first]
        progression[run, 0] = g_true
        for it in range(1, iterations + 1):
            for i in range(count):
                move_particle(
                    x[run, i],
                    v[run, i],
                    p[run, i],
                    g,
                    inertia[it],
                    c1,
                    c2,
                    lower,
                    upper,
                    pulls[run, it - 1, i],
                )
                x_true = fitness_point(code, x[run, i], scale, phase)
                x_read = noisy_reading(x_true, sigma, rng)
                p_now = noisy_reading(p_true[i], sigma, rng) if reevaluate else p_read[i]
                if x_read < p_now:
                    p[run, i] = x[run, i]
                    p_true[i], p_read[i] = x_true, x_read
            best, best_read = 0, np.inf
            for i in range(count):
                reading = noisy_reading(p_true[i], sigma, rng) if reevaluate else p_read[i]
                if reading < best_read:
                    best, best_read = i, reading
            g_now = noisy_reading(g_true, sigma, rng) if reevaluate else g_read
            if best_read < g_now:
                g[:] = p[run, best]
                g_true, g_read = p_true[best], best_read
            progression[run, it] = g_true
        g_out[run] = g
    return g_out, progression

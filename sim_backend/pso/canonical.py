"""Canonical (global-best) PSO under measurement noise, compiled across runs."""

from __future__ import annotations

import numba
import numpy as np

from sim_backend.pso.driver import run_swarms
from sim_backend.pso.functions import Problem, fitness_point
from sim_backend.pso.memory import keep_if_better, lowest_reading, read_swarm
from sim_backend.pso.motion import move_particle
from sim_backend.pso.noise import LOW_SLOT, N_SLOT, P_SLOT, X_SLOT, noisy_reading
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


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _pso_kernel(
    code,
    scale,
    phase,
    lower,
    upper,
    radius,
    x,
    v,
    pulls,
    inertia,
    c1,
    c2,
    sigma,
    reevaluate,
    draws,
    rng,
):
    """Every run's swarm from its initial positions x and velocities v (runs, particles, d).

    ``radius`` is unused (one shared best); it keeps the driver's single kernel signature.
    Stored bests compare as ``memory`` says (re-evaluated or cached readings).
    Returns g (runs, d) and the true fitness of g at iterations 0..T (runs, T + 1).
    """
    runs, count, dims = x.shape
    iterations = inertia.shape[0] - 1
    g_out = np.empty((runs, dims))
    progression = np.empty((runs, iterations + 1))
    p = x.copy()
    p_true = np.empty(count)
    p_read = np.empty(count)
    g = np.empty((1, dims))  # the shared best, as a one-row array for move_particle
    for run in range(runs):
        xr, vr, pr, pulls_r = x[run], v[run], p[run], pulls[run]
        read_swarm(code, xr, scale, phase, sigma, draws[run, 0, X_SLOT], p_true, p_read)
        first = np.argmin(p_read)
        g[0] = pr[first]
        g_true, g_read = p_true[first], p_read[first]
        progression[run, 0] = g_true
        for it in range(1, iterations + 1):
            z = draws[run, it]
            for i in range(count):
                move_particle(xr, vr, i, pr, g, 0, inertia[it], c1, c2, lower, upper, pulls_r, it)
                x_true = fitness_point(code, xr, i, scale, phase)
                x_read = noisy_reading(x_true, sigma, z[X_SLOT, i])
                keep_if_better(
                    xr, i, x_true, x_read, pr, p_true, p_read, sigma, reevaluate, z[P_SLOT, i]
                )
            best, best_read = lowest_reading(p_true, p_read, sigma, reevaluate, z[LOW_SLOT])
            g_now = noisy_reading(g_true, sigma, z[N_SLOT, 0]) if reevaluate else g_read
            if best_read < g_now:
                g[0] = pr[best]
                g_true, g_read = p_true[best], best_read
            progression[run, it] = g_true
        g_out[run] = g[0]
    return g_out, progression

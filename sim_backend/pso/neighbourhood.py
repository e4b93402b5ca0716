"""Neighbourhood PSO (NPSO): only particles within a radius share their best, under noise."""

from __future__ import annotations

import numba
import numpy as np

from sim_backend.pso.driver import run_swarms
from sim_backend.pso.functions import Problem, fitness_point
from sim_backend.pso.motion import move_particle
from sim_backend.pso.noise import noisy_reading
from sim_backend.pso.params import SwarmParams, SwarmTrace
from sim_backend.pso.sharing import sweep_run


@numba.njit(cache=True, inline="always")
def sweep_ascending(iteration: int) -> bool:
    """The sweep runs in ascending index order on odd iterations, descending on even ones."""
    return iteration % 2 == 1


def run_npso(
    problem: Problem,
    params: SwarmParams,
    runs: int,
    rng: np.random.Generator,
    threads: int | None = None,
) -> SwarmTrace:
    """Run ``runs`` independent NPSO swarms; the reported best is the best n_i by noisy reading
    (``threads``: wall time only)."""
    return run_swarms(_npso_kernel, problem, params, runs, rng, threads)


@numba.njit(cache=True)
def _reported_best(n_true, n_read, sigma, reevaluate, rng) -> int:
    """Index of the neighbourhood best a robot would report (lowest noisy reading)."""
    best, best_read = 0, np.inf
    for i in range(n_true.shape[0]):
        reading = noisy_reading(n_true[i], sigma, rng) if reevaluate else n_read[i]
        if reading < best_read:
            best, best_read = i, reading
    return best


@numba.njit(cache=True, nogil=True)
def _npso_kernel(
    code, scale, phase, lower, upper, radius, x, v, pulls, inertia, c1, c2, sigma, reevaluate, rng
):
    """Every run's NPSO swarm from initial positions x and velocities v (runs, particles, d).

    Per iteration: move (towards p_i and n_i), update p_i and n_i from one reading of the new
    position, share by the alternating sweep, report the best n_i. Returns the reported best
    at the end (runs, d) and its true fitness at iterations 0..T (runs, T + 1).
    """
    runs, count, dims = x.shape
    iterations = inertia.shape[0] - 1
    reported_out = np.empty((runs, dims))
    progression = np.empty((runs, iterations + 1))
    p, n = x.copy(), x.copy()
    p_true, p_read = np.empty(count), np.empty(count)
    n_true, n_read = np.empty(count), np.empty(count)
    for run in range(runs):
        for i in range(count):
            p_true[i] = fitness_point(code, x[run, i], scale, phase)
            p_read[i] = noisy_reading(p_true[i], sigma, rng)
            n_true[i], n_read[i] = p_true[i], p_read[i]
        reported = _reported_best(n_true, n_read, sigma, reevaluate, rng)
        progression[run, 0] = n_true[reported]
        for it in range(1, iterations + 1):
            for i in range(count):
                move_particle(
                    x[run, i],
                    v[run, i],
                    p[run, i],
                    n[run, i],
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
                n_now = noisy_reading(n_true[i], sigma, rng) if reevaluate else n_read[i]
                if x_read < n_now:
                    n[run, i] = x[run, i]
                    n_true[i], n_read[i] = x_true, x_read
            sweep_run(
                x[run], n[run], n_true, n_read, radius, sigma, reevaluate, sweep_ascending(it), rng
            )
            reported = _reported_best(n_true, n_read, sigma, reevaluate, rng)
            progression[run, it] = n_true[reported]
        reported_out[run] = n[run, reported]
    return reported_out, progression

"""Neighbourhood PSO (NPSO): only particles within a radius share their best, under noise."""

from __future__ import annotations

import numba
import numpy as np

from sim_backend.pso.driver import run_swarms
from sim_backend.pso.functions import Problem, fitness_point
from sim_backend.pso.memory import keep_if_better, lowest_reading, read_swarm
from sim_backend.pso.motion import move_particle
from sim_backend.pso.noise import LOW_SLOT, N_SLOT, P_SLOT, X_SLOT, noisy_reading
from sim_backend.pso.params import SwarmParams, SwarmTrace
from sim_backend.pso.sharing import sweep_run


@numba.njit(cache=True, inline="always", error_model="numpy")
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


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _npso_kernel(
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
        xr, vr, pr, nr, pulls_r = x[run], v[run], p[run], n[run], pulls[run]
        read_swarm(code, xr, scale, phase, sigma, draws[run, 0, X_SLOT], p_true, p_read)
        n_true[:], n_read[:] = p_true, p_read
        reported, _ = lowest_reading(n_true, n_read, sigma, reevaluate, draws[run, 0, LOW_SLOT])
        progression[run, 0] = n_true[reported]
        for it in range(1, iterations + 1):
            z = draws[run, it]
            for i in range(count):
                move_particle(xr, vr, i, pr, nr, i, inertia[it], c1, c2, lower, upper, pulls_r, it)
                x_true = fitness_point(code, xr, i, scale, phase)
                x_read = noisy_reading(x_true, sigma, z[X_SLOT, i])
                keep_if_better(
                    xr, i, x_true, x_read, pr, p_true, p_read, sigma, reevaluate, z[P_SLOT, i]
                )
                keep_if_better(
                    xr, i, x_true, x_read, nr, n_true, n_read, sigma, reevaluate, z[N_SLOT, i]
                )
            sweep_run(xr, nr, n_true, n_read, radius, sigma, reevaluate, sweep_ascending(it), rng)
            reported, _ = lowest_reading(n_true, n_read, sigma, reevaluate, z[LOW_SLOT])
            progression[run, it] = n_true[reported]
        reported_out[run] = nr[reported]
    return reported_out, progression

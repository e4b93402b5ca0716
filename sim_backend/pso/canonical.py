"""Canonical (global-best) PSO under measurement noise, compiled across runs."""

from __future__ import annotations

import numba
import numpy as np

from sim_backend.pso.blocks import run_blocks
from sim_backend.pso.functions import Problem, fitness_point
from sim_backend.pso.motion import inertia_weights, initial_swarm, move_particle, random_pulls
from sim_backend.pso.noise import noisy_reading
from sim_backend.pso.params import SwarmParams, SwarmTrace


def run_pso(
    problem: Problem,
    params: SwarmParams,
    runs: int,
    rng: np.random.Generator,
    threads: int | None = None,
) -> SwarmTrace:
    """Run ``runs`` independent global-best swarms; the reported best is g.

    The runs go in fixed blocks with streams of their own (see ``blocks``); ``threads``
    changes only the wall time.
    """

    def simulate(block_runs: int, block_rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        x, v = initial_swarm(problem, block_runs, params.particles, block_rng)
        return _pso_kernel(
            problem.code,
            problem.scale,
            problem.phase,
            problem.lower,
            problem.upper,
            x,
            v,
            random_pulls(block_runs, params, problem.dims, block_rng),
            inertia_weights(params),
            params.cognitive,
            params.social,
            params.sigma,
            params.memory == "reevaluate",
            block_rng,
        )

    blocks = run_blocks(runs, rng, simulate, threads)
    evaluations = runs * params.particles * (params.iterations + 1)
    return SwarmTrace(
        final_best=np.concatenate([b[0] for b in blocks]),
        progression=np.concatenate([b[1] for b in blocks]),
        evaluations=evaluations,
    )


@numba.njit(cache=True, nogil=True)
def _pso_kernel(
    code, scale, phase, lower, upper, x, v, pulls, inertia, c1, c2, sigma, reevaluate, rng
):
    """Every run's swarm from its initial positions x and velocities v (runs, particles, d).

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

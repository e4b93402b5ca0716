"""Running a compiled swarm kernel (PSO or NPSO) over a batch of runs, block by block."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sim_backend.pso.blocks import run_blocks
from sim_backend.pso.functions import Problem
from sim_backend.pso.motion import inertia_weights, initial_swarm, random_pulls
from sim_backend.pso.noise import kernel_draws
from sim_backend.pso.params import SwarmParams, SwarmTrace

# kernel(code, scale, phase, lower, upper, radius, x, v, pulls, inertia, c1, c2, sigma,
#        reevaluate, draws, rng) -> (reported best (runs, d), progression (runs, T + 1))
SwarmKernel = Callable[..., tuple[np.ndarray, np.ndarray]]


def run_swarms(
    kernel: SwarmKernel,
    problem: Problem,
    params: SwarmParams,
    runs: int,
    rng: np.random.Generator,
    threads: int | None = None,
) -> SwarmTrace:
    """``runs`` independent swarms of one kernel, in fixed blocks with streams of their own.

    Each block draws its initial swarm, its r1/r2 pulls and the normals of its fixed readings
    from its own stream (the sharing sweep draws the rest as it goes), then runs the compiled
    kernel, which releases the GIL; ``threads`` changes only the wall time.
    """
    inertia = inertia_weights(params)

    def simulate(block_runs: int, block_rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        x, v = initial_swarm(problem, block_runs, params.particles, block_rng)
        pulls = random_pulls(block_runs, params, problem.dims, block_rng)
        draws = kernel_draws(
            block_runs, params.iterations, params.particles, params.sigma, block_rng
        )
        return kernel(
            problem.code,
            problem.scale,
            problem.phase,
            problem.lower,
            problem.upper,
            problem.radius,
            x,
            v,
            pulls,
            inertia,
            params.cognitive,
            params.social,
            params.sigma,
            params.memory == "reevaluate",
            draws,
            block_rng,
        )

    blocks = run_blocks(runs, rng, simulate, threads)
    return SwarmTrace(
        final_best=np.concatenate([block[0] for block in blocks]),
        progression=np.concatenate([block[1] for block in blocks]),
        evaluations=runs * params.particles * (params.iterations + 1),
    )

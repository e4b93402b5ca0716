"""The particle study's memory: the arrays a chunk's blocks draw (``random_pulls``,
``kernel_draws``, the swarm and its progression) and the progression kept of every run."""

from __future__ import annotations

from sim_backend.executors.footprint import Footprint
from sim_backend.pso.blocks import BLOCK_RUNS, block_sizes, default_threads
from sim_backend.pso.config import StudyConfig
from sim_backend.pso.noise import SLOTS
from sim_backend.pso.study import scenarios

FLOAT = 8
ROW_BYTES = 256  # a run's row of the runs table (its scalar columns, the list cell's object)


def block_bytes(config: StudyConfig, runs: int = BLOCK_RUNS) -> int:
    """One block of ``runs`` runs: r1/r2 pulls (runs, T, P, 2, d), the normals of its fixed
    readings (runs, T + 1, SLOTS, P), the swarm x, v and bests (runs, P, d) and the
    progression (runs, T + 1), all float64."""
    t, p, d = config.iterations, config.particles, config.dims
    pulls = runs * t * p * 2 * d
    draws = runs * (t + 1) * SLOTS * p
    swarm = 4 * runs * p * d
    progression = runs * (t + 1)
    return FLOAT * (pulls + draws + swarm + progression)


def study_footprint(config: StudyConfig, workers: int = 1, threads: int | None = None) -> Footprint:
    """``workers`` chunks at once here, each running ``threads`` of its blocks at once
    (default: every core); every run's progression kept twice (the chunks', the table's)."""
    threads = default_threads() if threads is None else threads
    blocks = block_sizes(config.chunk_runs)
    in_chunk = min(threads, len(blocks)) * block_bytes(config, blocks[0])
    chunks = len(scenarios(config)) * -(-config.runs // config.chunk_runs)
    runs = len(scenarios(config)) * config.runs
    return Footprint(
        working=min(workers, chunks) * in_chunk,
        kept=runs * (2 * FLOAT * (config.iterations + 1) + ROW_BYTES),
    )

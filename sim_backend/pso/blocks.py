"""Splitting a batch of runs into fixed blocks, each with its own random stream, run on threads.

The blocks are fixed by the batch size alone (``BLOCK_RUNS`` runs each, streams spawned from
the batch's Generator in block order), so the results never depend on how many threads ran
them; the compiled kernels release the GIL, so the threads use every core.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

import numpy as np

BLOCK_RUNS = 8
Result = TypeVar("Result")


def default_threads() -> int:
    """Threads for a batch: every core this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def block_sizes(runs: int) -> list[int]:
    """How many runs each block of a batch holds (all ``BLOCK_RUNS`` but the last)."""
    full, rest = divmod(runs, BLOCK_RUNS)
    return [BLOCK_RUNS] * full + ([rest] if rest else [])


def run_blocks(
    runs: int,
    rng: np.random.Generator,
    simulate: Callable[[int, np.random.Generator], Result],
    threads: int | None = None,
) -> list[Result]:
    """``simulate(block_runs, block_rng)`` for every block of a batch, in block order."""
    sizes = block_sizes(runs)
    streams = rng.spawn(len(sizes))
    threads = default_threads() if threads is None else max(1, threads)
    if threads == 1 or len(sizes) == 1:
        return [simulate(size, stream) for size, stream in zip(sizes, streams, strict=True)]
    with ThreadPoolExecutor(max_workers=min(threads, len(sizes))) as pool:
        return list(pool.map(simulate, sizes, streams))

"""Splitting a batch of runs into fixed blocks, each with its own random stream, run on threads.

The blocks are fixed by the batch size alone (``BLOCK_RUNS`` runs each, streams spawned from
the batch's Generator in block order), so the results never depend on how many threads ran
them; the compiled kernels release the GIL, so the threads use every core. The blocks run on
daemon threads while the calling thread waits, so a KeyboardInterrupt (a second Ctrl-C) is
raised at once: no block starts after it, and a kernel running (which cannot be stopped
mid-call) is left to end with the process instead of holding up its exit.
"""

from __future__ import annotations

import os
import queue
import threading
from collections.abc import Callable, Sequence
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
    return on_daemon_threads(simulate, list(zip(sizes, streams, strict=True)), threads)


def on_daemon_threads(
    simulate: Callable[..., Result], blocks: Sequence[tuple], threads: int
) -> list[Result]:
    """``simulate(*block)`` for every block on up to ``threads`` daemon threads, in block
    order; the first error of a block is raised once the others stopped, and an exception in
    the waiting thread (KeyboardInterrupt) is raised at once, the blocks not started dropped."""
    todo: queue.SimpleQueue[int] = queue.SimpleQueue()
    for index in range(len(blocks)):
        todo.put(index)
    results: list = [None] * len(blocks)
    errors: list[BaseException] = []
    abandoned = threading.Event()

    def work() -> None:
        while not abandoned.is_set():
            try:
                index = todo.get_nowait()
            except queue.Empty:
                return
            try:
                results[index] = simulate(*blocks[index])
            except BaseException as error:  # raised in the waiting thread
                errors.append(error)
                abandoned.set()

    workers = [
        threading.Thread(target=work, name=f"swarm-block-{n}", daemon=True)
        for n in range(max(1, min(threads, len(blocks))))
    ]
    for worker in workers:
        worker.start()
    try:
        for worker in workers:
            worker.join()
    except BaseException:
        abandoned.set()
        raise
    if errors:
        raise errors[0]
    return results

"""The embedded default: tasks one after another in this process, or spread over local processes.

In this process (``workers=1``) a task runs with the caller's own stop request, so a first
Ctrl-C ends it at its next check. With ``workers > 1`` each task runs in a worker process that
ignores Ctrl-C; reports come back on a queue, and a stop request cancels the tasks not started
and tells the running ones (through an event) to end at their next check. An error, a closed
iteration or a KeyboardInterrupt (a second Ctrl-C, even while waiting for that check) ends the
worker processes at once. Each worker process
gets an equal share of the cores for its compiled loops. Worker processes start fresh
(``spawn``: no compiled-loop threads are forked), so a script that uses them needs the usual
``if __name__ == "__main__":`` guard.
"""

from __future__ import annotations

import multiprocessing
import os
import queue
import signal
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any

from sim_backend.executors.base import (
    Executor,
    ProgressTally,
    ShouldStop,
    TaskFn,
    TaskReporter,
    never,
)

POLL_S = 0.1  # how often the parent looks at reports and the stop request while tasks run


class LocalExecutor(Executor):
    """Tasks in this process (``workers=1``) or in ``workers`` local processes."""

    name = "local"

    def __init__(self, workers: int = 1) -> None:
        if workers < 1:
            raise ValueError(f"workers must be at least 1, got {workers}")
        self.workers = workers

    def run(
        self,
        fn: TaskFn,
        items: Sequence[Any],
        progress: Callable[[int], None] | None = None,
        stop: ShouldStop | None = None,
    ) -> Iterator[tuple[int, Any]]:
        stop = stop or never
        tally = ProgressTally(progress)
        if self.workers == 1 or len(items) <= 1:
            yield from _in_process(fn, items, tally, stop)
        else:
            yield from self._in_processes(fn, items, tally, stop)

    def _in_processes(
        self, fn: TaskFn, items: Sequence[Any], tally: ProgressTally, stop: ShouldStop
    ) -> Iterator[tuple[int, Any]]:
        context = multiprocessing.get_context("spawn")
        reports = context.Queue()
        stopping = context.Event()
        threads = max(1, _cores() // self.workers)
        others = set(multiprocessing.active_children())
        pool = ProcessPoolExecutor(
            max_workers=min(self.workers, len(items)),
            mp_context=context,
            initializer=_start_worker,
            initargs=(reports, stopping, threads),
        )
        futures: dict[Future, int] = {
            pool.submit(_run_in_worker, fn, index, item): index for index, item in enumerate(items)
        }
        workers = set(multiprocessing.active_children()) - others
        ended = False  # the loop ended by itself (all done, or a stop request)
        try:
            while futures:
                done, _ = wait(futures, timeout=POLL_S, return_when=FIRST_COMPLETED)
                _drain(reports, tally)
                for future in done:
                    index = futures.pop(future)
                    result = future.result()
                    if result is not None:
                        yield index, result
                if stop():
                    break
            ended = True
        finally:
            stopping.set()
            _release(pool, workers, graceful=ended)
            _drain(reports, tally)


def _release(pool: ProcessPoolExecutor, workers: set, graceful: bool) -> None:
    """Shut the pool down: gracefully (the running tasks end at their next check), or at once
    (the workers ended) after an error, a closed iteration or a KeyboardInterrupt, which is
    also what a KeyboardInterrupt during a graceful wait (a second Ctrl-C) comes to."""
    try:
        if graceful:
            pool.shutdown(wait=True, cancel_futures=True)
            return
    except BaseException:
        _end(pool, workers)
        raise
    _end(pool, workers)


def _end(pool: ProcessPoolExecutor, workers: set) -> None:
    """End the worker processes at once (they compute only: what they held was not finished).
    The pool is not waited for: its manager thread sees the workers gone and ends by itself,
    whereas closing its queues under it (a second Ctrl-C during a graceful shutdown) made it
    print a traceback."""
    for worker in workers:
        worker.terminate()
    pool.shutdown(wait=False, cancel_futures=True)


def _in_process(
    fn: TaskFn, items: Sequence[Any], tally: ProgressTally, stop: ShouldStop
) -> Iterator[tuple[int, Any]]:
    """Each task in turn in this process, until one is stopped or a stop is requested."""
    for index, item in enumerate(items):
        if stop():
            return
        result = fn(item, TaskReporter(index, tally.update), stop)
        if result is None:
            return
        yield index, result


def _cores() -> int:
    """The cores this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


_worker: dict[str, Any] = {}


def _start_worker(reports, stopping, threads: int) -> None:
    """A worker process: Ctrl-C is the parent's, compiled loops use ``threads`` threads."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _worker.update(reports=reports, stopping=stopping)
    import numba

    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))


def _run_in_worker(fn: TaskFn, index: int, item: Any) -> Any:
    """One task in a worker process, reporting to the parent's queue."""
    reports, stopping = _worker["reports"], _worker["stopping"]
    return fn(item, TaskReporter(index, lambda i, done: reports.put((i, done))), stopping.is_set)


def _drain(reports, tally: ProgressTally) -> None:
    """Pass every report waiting on the queue to the tally."""
    while True:
        try:
            index, done = reports.get_nowait()
        except queue.Empty:
            return
        tally.update(index, done)

"""The executor interface: independent tasks in, (index, result) out as each one finishes.

A task is ``fn(item, report, should_stop)``: ``report(n)`` adds n units of work done (robot-ticks,
runs), ``should_stop()`` turns true when the caller asked to stop, and a task that saw it may
return None (unfinished, dropped). ``fn`` must be a module-level function so that it reaches other
processes and machines by name. Results do not depend on the executor: each task is seeded by
its item alone (fixed-size chunks of runs), never by the worker that runs it.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Sequence
from types import TracebackType
from typing import Any

from sim_backend.errors import SimError

Report = Callable[[int], None]
ShouldStop = Callable[[], bool]
TaskFn = Callable[[Any, Report, ShouldStop], Any]


class ExecutorError(SimError):
    """An executor cannot start or reach its workers (the message names the option and why)."""


def never() -> bool:
    """A stop request that is never made."""
    return False


class ProgressTally:
    """Work per task as its workers report it (cumulative counts), passed on as increases.

    A retried task reports from zero again; only the part beyond what it reported before counts,
    so the sum never counts work twice.
    """

    def __init__(self, progress: Callable[[int], None] | None) -> None:
        self._progress = progress
        self._done: dict[int, int] = {}

    def update(self, index: int, done: int) -> None:
        """Task ``index`` has done ``done`` units in all."""
        grown = done - self._done.get(index, 0)
        if grown > 0:
            self._done[index] = done
            if self._progress is not None:
                self._progress(grown)


class TaskReporter:
    """The ``report`` a task calls: sums its increments and sends (index, total) to ``sink``."""

    def __init__(self, index: int, sink: Callable[[int, int], None]) -> None:
        self.index = index
        self.sink = sink
        self.done = 0

    def __call__(self, units: int) -> None:
        self.done += int(units)
        self.sink(self.index, self.done)


class Executor(ABC):
    """Runs independent tasks and yields their results as they finish; a context manager
    that starts its workers on entry and releases them on exit."""

    name = "executor"

    def __enter__(self) -> Executor:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def start(self) -> None:
        """Make the workers ready (a no-op where there is nothing to start)."""
        return None

    def close(self) -> None:
        """Release the workers (idempotent)."""
        return None

    @abstractmethod
    def run(
        self,
        fn: TaskFn,
        items: Sequence[Any],
        progress: Callable[[int], None] | None = None,
        stop: ShouldStop | None = None,
    ) -> Iterator[tuple[int, Any]]:
        """``fn`` on every item; yields (index in ``items``, result) in the order tasks finish.

        ``progress`` is told the work units as tasks report them, summed over every worker.
        Once ``stop()`` is true, no task starts, running ones are cancelled and the iteration
        ends; what was yielded is kept.
        """

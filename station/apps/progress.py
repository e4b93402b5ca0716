"""Long work on the command line, the same way in every command: a progress bar on stderr,
the first Ctrl-C as a request to stop at a safe point, and one line when it was interrupted.

``with long_work("sweep", total=..., unit="robot-ticks", stopping="...") as work:`` gives the
bar (``work.update``, ``work.reach``, ``work.write``) and the stop request (``work.stop``,
a ``cancel`` callable, ``station.apps.interrupts.StopRequest``); afterwards
``interrupted("sweep", "kept ...")`` says ``kilostation sweep: interrupted; kept ...`` on
stderr and gives the exit status, 130. The bar is left out when stderr is not a terminal,
unless the command always shows it (``shown=True``: its count is what a user watches).
"""

from __future__ import annotations

import contextlib
import signal
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from station.apps.interrupts import EXIT_INTERRUPTED, StopRequest

# A trial ends on `kill` (SIGTERM) as on Ctrl-C: its robots paused, what was recorded kept.
TRIAL_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class LongWork:
    """A command's progress bar and its stop request (see the module docstring)."""

    def __init__(self, bar: Any, stop: StopRequest, options: dict[str, Any]) -> None:
        self.bar = bar
        self.stop = stop
        self._options = options

    def update(self, count: float = 1) -> None:
        """``count`` more units done."""
        self.bar.update(count)

    def reach(self, done: float) -> None:
        """``done`` units done so far (clamped to the bar, to a tenth): lab seconds, say."""
        total = self.bar.total if self.bar.total is not None else done
        self.bar.update(round(min(max(done, 0.0), total) - self.bar.n, 1))

    def write(self, text: str) -> None:
        """A line on stderr above the bar."""
        self.bar.write(text, file=sys.stderr)

    def restart(self, desc: str, total: float | None, stopping: str) -> None:
        """A new stage of the work: a fresh bar, and what the first Ctrl-C now stops."""
        self.bar.close()
        self.bar = _bar(desc, total, **self._options)
        self.stop.what = stopping


def _bar(desc: str, total: float | None, **options: Any):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, file=sys.stderr, **options)


@contextlib.contextmanager
def long_work(
    desc: str,
    *,
    total: float | None,
    unit: str,
    stopping: str,
    initial: float = 0,
    unit_scale: bool = False,
    signals: Sequence[signal.Signals] = (signal.SIGINT,),
    shown: bool = False,
) -> Iterator[LongWork]:
    """A progress bar (``desc``, ``total`` ``unit``s, ``initial`` done already; on a terminal
    only unless ``shown``) and the first Ctrl-C (or another of ``signals``) turned into
    ``work.stop``; ``stopping`` is what the command says it does then."""
    options = {"unit": unit, "unit_scale": unit_scale, "dynamic_ncols": True}
    options["disable"] = False if shown else None
    with StopRequest(stopping, signals=signals) as stop:
        work = LongWork(_bar(desc, total, initial=initial, **options), stop, options)
        try:
            yield work
        finally:
            work.bar.close()


def interrupted(command: str, then: str) -> int:
    """Say that ``command`` (``sweep``, ``trial run``) was interrupted and what it kept or
    how to go on; the exit status for it (130)."""
    print(f"kilostation {command}: interrupted; {then}", file=sys.stderr)
    return EXIT_INTERRUPTED


@contextlib.contextmanager
def calibration_session(lab_folder: Path, plan_s: float, label: str) -> Iterator[Any]:
    """A calibration Session on ``lab_folder`` with a progress bar (lab seconds, rate, ETA),
    its notes as lines starting ``label:``, and the one Ctrl-C mechanism (its cancel)."""
    from station.procedures.calibration.session import Session

    with long_work(
        label,
        total=round(plan_s, 1),
        unit="lab s",
        stopping="stopping after this step; what was measured is kept",
    ) as work:

        def progress(lab_s: float, doing: str) -> None:
            work.bar.set_postfix_str(doing, refresh=False)
            work.update(round(lab_s, 2))

        yield Session(
            Path(lab_folder),
            progress=progress,
            cancel=work.stop,
            notify=lambda text: work.write(f"{label}: {text}"),
        )

"""Ctrl-C, the same way in every command: the first stops at a safe point, the second at once.

The first Ctrl-C only sets a flag that the long work checks between pieces of work (between
packets of an upload, chunks of a study, frames of tracking), so what finished is kept and
the OHC is left quiet; the command then says it was interrupted and exits 130. A second
Ctrl-C raises KeyboardInterrupt where the program is: context managers still run on the way
out (the OHC link sends STOP), and the CLI prints one line and exits 130 (a study command
says instead what its parts keep). Compiled kernels
cannot be interrupted mid-call anyway (a KeyboardInterrupt raised inside one comes back as a
SystemError); a handler runs when the kernel returns.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Sequence
from types import FrameType, TracebackType

EXIT_INTERRUPTED = 130


class StopRequest:
    """A context manager turning the first SIGINT (or another of ``signals``) into
    ``requested = True``; the next one raises KeyboardInterrupt.

    Calling the object returns ``requested``, so it serves as a ``cancel`` callable.
    Outside the main thread no handler can be installed and Ctrl-C keeps Python's default.
    """

    def __init__(
        self,
        what: str = "stopping after the current piece of work",
        *,
        signals: Sequence[signal.Signals] = (signal.SIGINT,),
    ) -> None:
        self.what = what
        self.signals = tuple(signals)
        self.requested = False
        self._previous: dict[signal.Signals, object] = {}

    def __call__(self) -> bool:
        return self.requested

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():
            for number in self.signals:
                self._previous[number] = signal.signal(number, self._handle)
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        for number, previous in self._previous.items():
            signal.signal(number, previous)  # type: ignore[arg-type]
        self._previous.clear()

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        print(f"\ninterrupt: {self.what} (Ctrl-C again to stop at once)", file=sys.stderr)

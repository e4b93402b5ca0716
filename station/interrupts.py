"""Ctrl-C as a request to stop at the next safe point, for long studies and trials.

Compiled kernels cannot be interrupted mid-call (a KeyboardInterrupt raised inside one comes
back as a SystemError), so the first Ctrl-C only sets a flag the loop checks between pieces of
work; a second Ctrl-C interrupts at once.
"""

from __future__ import annotations

import signal
import sys
import threading
from types import FrameType, TracebackType


class StopRequest:
    """A context manager turning the first SIGINT into ``requested = True``."""

    def __init__(self, what: str = "stopping after the current piece of work") -> None:
        self.what = what
        self.requested = False
        self._previous: object = None
        self._installed = False

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)
            self._installed = True
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._installed:
            signal.signal(signal.SIGINT, self._previous)  # type: ignore[arg-type]
            self._installed = False

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        print(f"\ninterrupt: {self.what} (Ctrl-C again to abort now)", file=sys.stderr)

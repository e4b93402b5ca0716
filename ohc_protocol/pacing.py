"""Waiting between packets: interruptible sleeps and the pacing the OHC needs.

While the OHC sends a boot page over IR it has interrupts off for about 117 ms and loses any
serial byte that arrives; packets are therefore spaced at least ``gap_s`` apart (start to
start, as kilogui's 130 ms timer spaces them).
"""

from __future__ import annotations

import time
from collections.abc import Callable

Cancel = Callable[[], bool]

# Longest single sleep, so that a cancel request is seen within this many seconds.
POLL_S = 0.02


def wait(seconds: float, cancel: Cancel | None = None) -> bool:
    """Sleep ``seconds``; return False early (and at once) if ``cancel()`` becomes true."""
    deadline = time.monotonic() + max(0.0, seconds)
    while True:
        if cancel is not None and cancel():
            return False
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return True
        time.sleep(min(remaining, POLL_S))


class Pacer:
    """Spaces events at least ``gap_s`` apart (seconds, start to start).

    The gap may change between events; the next wait uses the gap in force then.
    """

    def __init__(self, gap_s: float) -> None:
        self.gap_s = gap_s
        self._last = -float("inf")

    def wait_turn(self, cancel: Cancel | None = None) -> bool:
        """Wait until the next event may start; False if cancelled while waiting."""
        return wait(self._last + self.gap_s - time.monotonic(), cancel)

    def mark(self) -> None:
        """Record that an event started now."""
        self._last = time.monotonic()

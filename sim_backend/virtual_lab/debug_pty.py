"""A wired robot's debug serial port: a pty the lab writes that robot's printed lines to.

On a real lab one robot is wired to the PC through a serial adapter; here ``DebugPty``
stands in for the adapter: its ``path`` opens like any serial port (38400 8N1, as the
robot's UART runs), and ``write_line`` queues a line the robot printed. A thread writes the
queue into the pty, so a world stepping fast is never held up by a slow reader (and the
lines wait, in order, until someone reads them).
"""

from __future__ import annotations

import os
import queue
import threading

from .pty import PtyPair

POLL_S = 0.02


class DebugPty:
    """A pty carrying one robot's debug output; ``close()`` ends it (idempotent)."""

    def __init__(self) -> None:
        self._pty = PtyPair()
        self.path = self._pty.path
        self.lines_written = 0
        self._queue: queue.Queue[bytes] = queue.Queue()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._write, name="debug-serial", daemon=True)
        self._thread.start()

    def write_line(self, text: str) -> None:
        """Queue one printed line (a newline is added)."""
        self._queue.put((text + "\n").encode())

    def _write(self) -> None:
        pending = b""
        while not self._stop.is_set():
            if not pending:
                try:
                    pending = self._queue.get(timeout=POLL_S)
                except queue.Empty:
                    continue
            try:
                written = os.write(self._pty.master, pending)
            except BlockingIOError:
                self._stop.wait(POLL_S)  # the reader has not caught up
                continue
            except OSError:
                return  # closed
            if written == len(pending):
                self.lines_written += 1
            pending = pending[written:]

    def close(self) -> None:
        """Stop writing and close the pty."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._pty.close()


def wire(live, uid: int) -> DebugPty:
    """Wire the robot with ``uid`` in ``live`` (a LiveWorld) to a new DebugPty: its printed
    lines go there from now on. A uid that no robot, or two robots, have is refused."""
    from sim_backend.errors import SimError

    rows = [int(r) for r in (live.swarm.uid == uid).nonzero()[0]]
    if len(rows) != 1:
        found = "no robot" if not rows else f"{len(rows)} robots"
        raise SimError(f"debug serial: {found} with uid {uid} to wire")
    pty = DebugPty()
    row = rows[0]

    def forward(robot: int, t_s: float, text: str) -> None:
        if robot == row:
            pty.write_line(text)

    live.on_debug_line = forward
    return pty

"""A raw pseudo-terminal pair: the virtual OHC reads the master, users open the slave path."""

from __future__ import annotations

import contextlib
import os
import termios
import tty

from sim_backend.errors import LabOpenError

# termios speed codes -> baud rates (B38400 -> 38400, ...).
SPEEDS = {
    getattr(termios, name): int(name[1:])
    for name in dir(termios)
    if name.startswith("B") and name[1:].isdigit()
}


class PtyPair:
    """An open pty pair whose slave is in raw mode, so bytes pass unchanged both ways."""

    def __init__(self) -> None:
        try:
            self.master, self.slave = os.openpty()
        except OSError as error:
            raise LabOpenError(f"cannot open a pseudo-terminal: {error.strerror}") from error
        tty.setraw(self.slave)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self.slave)
        self._closed = False

    def read(self, size: int = 4096) -> bytes:
        """Bytes written to the slave so far (empty when there are none)."""
        try:
            return os.read(self.master, size)
        except BlockingIOError:
            return b""

    def baud(self) -> int:
        """The baud rate the program on the slave side set (a pty keeps it, though it has no wire)."""
        return SPEEDS.get(termios.tcgetattr(self.slave)[5], 0)

    def close(self) -> None:
        """Close both ends; whoever holds the slave open then gets I/O errors. Idempotent."""
        if self._closed:
            return
        self._closed = True
        for fd in (self.master, self.slave):
            with contextlib.suppress(OSError):
                os.close(fd)

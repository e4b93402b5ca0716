"""A raw pseudo-terminal pair: the virtual OHC reads the master, users open the slave path."""

from __future__ import annotations

import contextlib
import os
import tty

from sim_backend.errors import LabOpenError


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

    def close(self) -> None:
        """Close both ends; whoever holds the slave open then gets I/O errors. Idempotent."""
        if self._closed:
            return
        self._closed = True
        for fd in (self.master, self.slave):
            with contextlib.suppress(OSError):
                os.close(fd)

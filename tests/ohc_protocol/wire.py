"""A real pseudo-terminal standing in for the OHC's port: records every byte, with times."""

from __future__ import annotations

import fcntl
import os
import select
import termios
import threading
import time
import tty

from ohc_protocol.decoder import StreamDecoder


class PtyWire:
    """Opens a pty pair; ``port`` is the slave path to give the link. A thread reads the master
    side and feeds a StreamDecoder, keeping ``(monotonic time, packet)`` for every packet."""

    def __init__(self) -> None:
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)
        # Holding the slave open keeps the master readable between the link's open and close.
        self.port = os.ttyname(self._slave)
        self.decoder = StreamDecoder()
        self.received: list[tuple[float, object]] = []
        self.raw = bytearray()
        self.reply = b""  # written back after each packet, like a device that answers
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.master], [], [], 0.02)
            if not ready:
                continue
            try:
                chunk = os.read(self.master, 4096)
            except OSError:
                return
            now = time.monotonic()
            self.raw += chunk
            for packet in self.decoder.feed(chunk):
                self.received.append((now, packet))
                if self.reply:
                    os.write(self.master, self.reply)

    def packets(self, settle_s: float = 0.1, timeout_s: float = 10.0) -> list:
        """The packets received so far, once in-flight bytes have arrived: no byte waits on the
        master side and none arrived for ``settle_s`` (a loaded machine may delay the reader)."""
        deadline = time.monotonic() + timeout_s
        while True:
            count = len(self.raw)
            time.sleep(settle_s)
            quiet = len(self.raw) == count and self._waiting() == 0
            if quiet or time.monotonic() >= deadline:
                return [packet for _, packet in self.received]

    def _waiting(self) -> int:
        """Bytes written by the link that the reader thread has not taken yet."""
        try:
            raw = fcntl.ioctl(self.master, termios.FIONREAD, b"\0\0\0\0")
        except OSError:
            return 0
        return int.from_bytes(raw, "little")

    def vanish(self) -> None:
        """Close the master side: the port goes away for whoever has it open."""
        self._stop.set()
        self._thread.join()
        os.close(self.master)
        os.close(self._slave)
        self.master = -1

    def close(self) -> None:
        if self.master >= 0:
            self.vanish()

"""Reading a robot's debug serial output: text lines at 38400 8N1, each with a timestamp.

A robot's ``printf`` goes to its UART; through a serial adapter it is the only data that
comes back from a robot besides the camera.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass

import serial

from ohc_protocol.errors import LinkLostError
from ohc_protocol.link import open_serial
from ohc_protocol.pacing import Cancel

READ_TIMEOUT_S = 0.05


@dataclass(frozen=True)
class DebugLine:
    """One line of output: ``t_s`` seconds since the reader opened (monotonic), the wall-clock
    time ``unix_s`` when its first byte arrived, and the text without its line ending."""

    t_s: float
    unix_s: float
    text: str


def split_lines(buffer: bytes) -> tuple[list[bytes], bytes]:
    """Complete lines in ``buffer`` (``\\n``-terminated, ``\\r`` stripped) and the remainder."""
    *complete, rest = buffer.split(b"\n")
    return [line.rstrip(b"\r") for line in complete], rest


class DebugSerialReader:
    """Reads timestamped lines from a serial port (any pyserial URL). Context manager."""

    def __init__(self, port: str) -> None:
        self.port = port
        self._serial = open_serial(port, timeout_s=READ_TIMEOUT_S)
        self._opened = time.monotonic()
        self._buffer = b""
        self._first_byte: tuple[float, float] | None = None
        self._pending: deque[DebugLine] = deque()

    def lines(
        self, duration_s: float | None = None, cancel: Cancel | None = None
    ) -> Iterator[DebugLine]:
        """Yield lines as they complete, for ``duration_s`` seconds (None: until cancelled).

        Each line is stamped when its first byte arrived. A line still unterminated at the end
        is yielded as it is; lines read but not yet yielded wait for the next call.
        """
        end = None if duration_s is None else time.monotonic() + duration_s
        while (end is None or time.monotonic() < end) and not (cancel is not None and cancel()):
            while self._pending:
                yield self._pending.popleft()
            self._pending.extend(self._read_chunk())
        while self._pending:
            yield self._pending.popleft()
        if self._buffer:
            line = self._line(self._buffer.rstrip(b"\r"))
            self._buffer, self._first_byte = b"", None
            yield line

    def _read_chunk(self) -> list[DebugLine]:
        """The lines completed by what the port has now (waiting up to READ_TIMEOUT_S)."""
        try:
            chunk = self._serial.read(max(1, self._serial.in_waiting))
        except (serial.SerialException, OSError) as error:
            raise LinkLostError(f"lost the debug serial port {self.port}: {error}") from None
        if not chunk:
            return []
        arrived = (time.monotonic(), time.time())
        if self._first_byte is None:
            self._first_byte = arrived
        complete, self._buffer = split_lines(self._buffer + chunk)
        lines = []
        for raw in complete:
            lines.append(self._line(raw))
            self._first_byte = arrived  # the next line's first byte came with this chunk
        if not self._buffer:
            self._first_byte = None
        return lines

    def _line(self, raw: bytes) -> DebugLine:
        mono, unix = self._first_byte or (time.monotonic(), time.time())
        return DebugLine(mono - self._opened, unix, raw.decode("utf-8", errors="replace"))

    def close(self) -> None:
        self._serial.close()

    def __enter__(self) -> DebugSerialReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

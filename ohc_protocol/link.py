"""The serial link to the OHC: 38400 8N1, no flow control, a device or a lab's pyserial URL.

A device path, a pty and ``loop://`` (or another URL ``ports.check_port_name`` allows) all
open through ``serial.serial_for_url``; with no port named, the one FTDI OHC attached is
used. A port is opened exclusively (a lock on the device): a second station on the same OHC
would stop the first one's broadcasts unseen, so it is refused with the holder's pid and
command line where the system tells them. The OHC never replies, so the link keeps track of
what it left the OHC doing: a repeating broadcast (FORWARDMSG, FORWARDRAWMSG) is always ended
with STOP, after the duration the caller sets, on close, on an exception and on Ctrl-C,
unless the caller explicitly asked to keep it going.
"""

from __future__ import annotations

import contextlib
import errno
import warnings

import serial

from ohc_protocol.clock import WALL_CLOCK, LabClock
from ohc_protocol.errors import LinkLostError, LinkOpenError
from ohc_protocol.messages import Message, MessageType
from ohc_protocol.pacing import Cancel, Pacer
from ohc_protocol.packets import (
    REPEATING_TYPES,
    ForwardMsg,
    ForwardMsgSingle,
    Packet,
    PacketType,
    Stop,
)
from ohc_protocol.ports import check_port_name, describe_holders, find_ohc_port

BAUDRATE = 38400
WRITE_TIMEOUT_S = 2.0
# Gap kept between any two packets this link sends, so that none lands while the OHC is
# busy sending a boot page (about 117 ms with interrupts off).
DEFAULT_PACKET_GAP_S = 0.130


LOCKED = (errno.EAGAIN, errno.EWOULDBLOCK)  # what flock says when another holds the lock


def open_serial(url: str, *, timeout_s: float | None = 0.0) -> serial.SerialBase:
    """Open ``url`` at 38400 8N1 without flow control, exclusively (a device or pty held by
    another opener is refused, naming the holder); an error names the port."""
    check_port_name(url)
    try:
        return serial.serial_for_url(
            url,
            baudrate=BAUDRATE,
            bytesize=serial.EIGHTBITS,
            parity=serial.PARITY_NONE,
            stopbits=serial.STOPBITS_ONE,
            xonxoff=False,
            rtscts=False,
            dsrdtr=False,
            timeout=timeout_s,
            write_timeout=WRITE_TIMEOUT_S,
            exclusive=True,
        )
    except serial.SerialException as error:
        if error.errno in LOCKED:
            raise LinkOpenError(
                f"cannot open serial port {url}: {describe_holders(url)}; "
                "close that station first (one station per OHC)"
            ) from None
        raise LinkOpenError(f"cannot open serial port {url}: {error}") from None
    except (ValueError, OSError) as error:
        raise LinkOpenError(f"cannot open serial port {url}: {error}") from None


class OHCLink:
    """An open connection to an OHC. Use as a context manager; ``close()`` is idempotent.

    ``packet_gap_s`` is the least time between two packets (lab seconds, start to start);
    every wait follows ``clock`` (the wall clock for hardware; a time-scaled clock to drive a
    virtual lab that runs faster than real time).
    """

    def __init__(
        self,
        port: str | None = None,
        *,
        packet_gap_s: float = DEFAULT_PACKET_GAP_S,
        clock: LabClock = WALL_CLOCK,
    ):
        self.port = port if port else find_ohc_port()
        self.clock = clock
        self._serial = open_serial(self.port)
        self._pacer = Pacer(packet_gap_s, clock)
        self.repeating: PacketType | None = None
        self.kept = False
        self.packets_sent = 0
        self.lost = False
        self._closed = False

    @property
    def packet_gap_s(self) -> float:
        """The least time between two packets (seconds, start to start)."""
        return self._pacer.gap_s

    @packet_gap_s.setter
    def packet_gap_s(self, gap_s: float) -> None:
        self._pacer.gap_s = gap_s

    def wait_turn(self, cancel: Cancel | None = None) -> bool:
        """Wait until the next packet may be sent; False if cancelled first."""
        return self._pacer.wait_turn(cancel)

    # -- sending -------------------------------------------------------------------------
    def send(self, packet: Packet, *, paced: bool = True) -> None:
        """Write one packet (after the pacing gap unless ``paced`` is False)."""
        if self._closed:
            raise LinkLostError(f"the link to {self.port} is closed")
        if paced:
            self._pacer.wait_turn()
        data = packet.encode()
        repeats = packet.TYPE in REPEATING_TYPES
        if repeats:  # before the write: a Ctrl-C right after it must still lead to STOP
            self.repeating, self.kept = packet.TYPE, False
        try:
            self._serial.write(data)
            self._serial.flush()
        except (serial.SerialException, OSError) as error:
            self.lost = True
            raise LinkLostError(f"lost the OHC port {self.port} while sending: {error}") from None
        self._pacer.mark()
        self.packets_sent += 1
        self.repeating = packet.TYPE if repeats else None
        self.kept = False

    def stop(self) -> None:
        """Send STOP: the OHC ends any repeating broadcast."""
        self.send(Stop())

    def broadcast(
        self,
        message: Message,
        duration_s: float,
        *,
        keep: bool = False,
        cancel: Cancel | None = None,
    ) -> bool:
        """Have the OHC repeat ``message`` for ``duration_s`` seconds, then send STOP.

        With ``keep`` the broadcast is left running (``close()`` then leaves it too). STOP is
        sent also when the wait ends by ``cancel``, an exception or Ctrl-C. Returns False if
        cancelled before the duration was up.
        """
        self.send(ForwardMsg(message))
        completed = False
        try:
            completed = self.clock.wait(duration_s, cancel)
        finally:
            if keep and completed:
                self.kept = True
            else:
                self.stop_or_explain()
        return completed

    def pause_and_stop(self, pause_s: float = 2.0) -> None:
        """The safe stop of a trial: WAKEUP (kilogui's Pause: robots go IDLE) for ``pause_s``
        seconds, then STOP. Ctrl-C during the pause still sends STOP."""
        self.broadcast(Message.command(MessageType.WAKEUP), pause_s)

    def send_once(self, message: Message) -> None:
        """Have the OHC send ``message`` a single time (FORWARDMSGSINGLE; no STOP needed)."""
        self.send(ForwardMsgSingle(message))

    def stop_or_explain(self) -> None:
        """Send STOP; if the port is gone, say that the OHC may still be broadcasting."""
        what = self.repeating.name if self.repeating is not None else "nothing"
        try:
            self.stop()
        except LinkLostError as error:
            raise LinkLostError(
                f"{error}; could not send STOP, so the OHC may still be repeating {what}: "
                "send STOP once the port is back, or power-cycle the OHC"
            ) from None

    # -- reading -------------------------------------------------------------------------
    def unexpected_input(self) -> int:
        """Discard and count bytes received from the OHC (kilolib's OHC firmware never sends any)."""
        try:
            waiting = self._serial.in_waiting
            return len(self._serial.read(waiting)) if waiting else 0
        except (serial.SerialException, OSError) as error:
            raise LinkLostError(f"lost the OHC port {self.port} while reading: {error}") from None

    # -- life cycle ------------------------------------------------------------------------
    def close(self, *, force_stop: bool = False) -> None:
        """Stop a broadcast this link left running (unless kept on purpose), close the port.

        A link whose port already failed (``lost``) is only closed: that failure was reported.
        """
        if self._closed:
            return
        try:
            if self.repeating is not None and not self.lost and (force_stop or not self.kept):
                self.stop_or_explain()
        finally:
            self._closed = True
            with contextlib.suppress(serial.SerialException, OSError):
                self._serial.close()

    @property
    def closed(self) -> bool:
        return self._closed

    def __enter__(self) -> OHCLink:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
            return
        try:
            self.close(force_stop=True)
        except LinkLostError:
            if not isinstance(exc, LinkLostError):
                raise

    def __del__(self) -> None:
        if not getattr(self, "_closed", True):
            warnings.warn(f"OHCLink to {self.port} was never closed", ResourceWarning, stacklevel=2)

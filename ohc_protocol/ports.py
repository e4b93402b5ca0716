"""Finding the OHC (its FTDI FT232 USB-serial chip has VID 0x0403, PID 0x6001), which port
names may be opened at all, and who holds a port another station has open.

A port is a device path (a serial device or a pty) or one of the pyserial URLs a lab needs to
reach an OHC: ``loop://`` (rehearsal), ``socket://`` and ``rfc2217://`` (an OHC behind a
network serial server). Every other URL is refused, above all those that write files
(``spy://...?file=`` truncates the file it names) or search devices (``hwgrep://``).
"""

from __future__ import annotations

import contextlib
import os
import stat
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from serial.tools import list_ports
from serial.tools.list_ports_common import ListPortInfo

from ohc_protocol.errors import PortNotFoundError, PortRefusedError

OHC_VID = 0x0403
OHC_PID = 0x6001
URL_SCHEMES = ("loop", "socket", "rfc2217")  # the pyserial URLs a port may be


def check_port_name(port: str) -> str:
    """``port`` if it may be opened: a device path or an allowed URL (``URL_SCHEMES``);
    otherwise a PortRefusedError that says what is allowed."""
    allowed = ", ".join(f"{scheme}://" for scheme in URL_SCHEMES)
    if "://" in port:
        scheme = port.split("://", 1)[0].lower()
        if scheme not in URL_SCHEMES:
            raise PortRefusedError(
                f"serial port {port} refused: {scheme}:// is not allowed; a port is a device "
                f"path, a pty or one of {allowed}"
            )
        return port
    try:
        mode = os.stat(port).st_mode
    except (OSError, ValueError):
        return port  # not there (yet): opening it says so
    if not stat.S_ISCHR(mode):
        raise PortRefusedError(
            f"serial port {port} refused: not a serial device; a port is a device path, "
            f"a pty or one of {allowed}"
        )
    return port


def describe_port(port: ListPortInfo) -> str:
    """One line about a serial port: device, VID:PID when known, description."""
    ids = f" {port.vid:04X}:{port.pid:04X}" if port.vid is not None and port.pid is not None else ""
    description = f" ({port.description})" if port.description not in (None, "", "n/a") else ""
    return f"{port.device}{ids}{description}"


def is_ohc(port: ListPortInfo) -> bool:
    """True if the port is an FTDI FT232 (the OHC's USB-serial chip)."""
    return port.vid == OHC_VID and port.pid == OHC_PID


def serial_ports() -> list[ListPortInfo]:
    """Every serial port the system lists, sorted by device name."""
    return sorted(list_ports.comports(), key=lambda port: port.device)


def find_ohc_port(ports: Sequence[ListPortInfo] | None = None) -> str:
    """The device of the one OHC attached; with none or several, an error listing what is there."""
    ports = serial_ports() if ports is None else list(ports)
    candidates = [port for port in ports if is_ohc(port)]
    if len(candidates) == 1:
        return candidates[0].device
    present = "; ".join(describe_port(port) for port in ports) or "none"
    if not candidates:
        raise PortNotFoundError(
            f"no OHC found (no FTDI {OHC_VID:04X}:{OHC_PID:04X} serial port); "
            f"serial ports present: {present}; name one with --port"
        )
    listed = ", ".join(port.device for port in candidates)
    raise PortNotFoundError(
        f"{len(candidates)} possible OHCs found ({listed}); choose one with --port"
    )


PROC = Path("/proc")
COMMAND_CHARS = 120  # a holder's command line is cut to this length in messages


@dataclass(frozen=True)
class PortHolder:
    """A process that holds a serial port: its pid and command line ("" when unreadable)."""

    pid: int
    command: str

    def describe(self) -> str:
        """``pid 1234 (kilostation trial run ...)``, or ``this process (pid 1234)``."""
        if self.pid == os.getpid():
            return f"this process (pid {self.pid})"
        return f"pid {self.pid} ({self.command})" if self.command else f"pid {self.pid}"


def port_holders(device: str, proc: Path = PROC) -> list[PortHolder]:
    """The processes holding ``device``: those with a lock on it (``/proc/locks``, where an
    exclusive open leaves its pid), else the other processes that have it open (their
    ``/proc/<pid>/fd`` links); empty where the system cannot tell."""
    try:
        status = os.stat(device)
    except OSError:
        return []
    pids = _locking_pids(status, proc) or _opening_pids(os.path.realpath(device), proc)
    return [PortHolder(pid, _command_line(pid, proc)) for pid in sorted(pids)]


def _locking_pids(status: os.stat_result, proc: Path) -> set[int]:
    """Pids of the flock locks on the file ``status`` describes (lines of ``/proc/locks``:
    ``1: FLOCK ADVISORY WRITE <pid> <major:minor:inode> 0 EOF``, device numbers in hex)."""
    wanted = (os.major(status.st_dev), os.minor(status.st_dev), status.st_ino)
    pids: set[int] = set()
    try:
        lines = (proc / "locks").read_text().splitlines()
    except OSError:
        return pids
    for line in lines:
        fields = line.split()
        if "FLOCK" not in fields:
            continue
        at = fields.index("FLOCK")
        try:
            pid, where = int(fields[at + 3]), fields[at + 4].split(":")
            found = (int(where[0], 16), int(where[1], 16), int(where[2]))
        except (IndexError, ValueError):
            continue
        if found == wanted:
            pids.add(pid)
    return pids


def _opening_pids(target: str, proc: Path) -> set[int]:
    """Pids other than this one with a file descriptor linked to ``target`` (those readable)."""
    pids: set[int] = set()
    for folder in proc.glob("[0-9]*"):
        pid = int(folder.name)
        if pid == os.getpid():
            continue
        with contextlib.suppress(OSError):
            if any(os.readlink(fd) == target for fd in (folder / "fd").iterdir()):
                pids.add(pid)
    return pids


def _command_line(pid: int, proc: Path) -> str:
    """The process's command line, cut to ``COMMAND_CHARS``; "" when it cannot be read."""
    try:
        raw = (proc / str(pid) / "cmdline").read_bytes()
    except OSError:
        return ""
    text = " ".join(part.decode(errors="replace") for part in raw.split(b"\0") if part)
    return text if len(text) <= COMMAND_CHARS else text[: COMMAND_CHARS - 3] + "..."


def describe_holders(device: str) -> str:
    """Who holds ``device``, for an error: ``in use by pid 1234 (...)``, or what is known."""
    holders = port_holders(device)
    if not holders:
        return "another program holds it (the system does not say which)"
    return "in use by " + ", ".join(holder.describe() for holder in holders)

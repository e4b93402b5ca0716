"""Finding the OHC (its FTDI FT232 USB-serial chip has VID 0x0403, PID 0x6001), and which
port names may be opened at all.

A port is a device path (a serial device or a pty) or one of the pyserial URLs a lab needs to
reach an OHC: ``loop://`` (rehearsal), ``socket://`` and ``rfc2217://`` (an OHC behind a
network serial server). Every other URL is refused, above all those that write files
(``spy://...?file=`` truncates the file it names) or search devices (``hwgrep://``).
"""

from __future__ import annotations

import os
import stat
from collections.abc import Sequence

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

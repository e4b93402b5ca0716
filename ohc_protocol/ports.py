"""Finding the OHC: its FTDI FT232 USB-serial chip has VID 0x0403, PID 0x6001."""

from __future__ import annotations

from collections.abc import Sequence

from serial.tools import list_ports
from serial.tools.list_ports_common import ListPortInfo

from ohc_protocol.errors import PortNotFoundError

OHC_VID = 0x0403
OHC_PID = 0x6001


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

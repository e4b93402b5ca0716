"""Which backend the panel drives, how to (re)open it on a chosen port, and the ports to choose.

A ``Connector`` holds everything but the serial port: the panel opens its backend with the
port the command line named (or the one FTDI OHC attached, as kilogui finds it), and opens
it again when the user chooses another port in the page. The simulator has no port.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ohc_protocol.ports import describe_port, is_ohc, serial_ports
from sim_backend.programs import ProgramRegistry
from station.backend import Backend, BackendError, backend_class


@dataclass(frozen=True)
class PortChoice:
    """A serial port the user may choose: its device, one line about it, whether it is an OHC."""

    device: str
    description: str
    ohc: bool


def port_choices(current: str | None = None) -> list[PortChoice]:
    """Every serial port the system lists (FTDI OHCs marked), and ``current`` if it is not
    among them (a pty or a URL)."""
    choices = [PortChoice(p.device, describe_port(p), is_ohc(p)) for p in serial_ports()]
    if current and all(choice.device != current for choice in choices):
        choices.insert(0, PortChoice(current, current, False))
    return choices


@dataclass
class Connector:
    """Opens the ``kind`` backend ("sim", "virtual", "real") with ``options`` and a port.

    ``port``: the port to open first (None: the one OHC attached; ignored by "sim").
    ``lab``: a virtual lab the panel started itself, closed with the panel.
    """

    kind: str
    options: dict[str, Any]
    registry: ProgramRegistry
    port: str | None = None
    lab: Any = None
    description: str = ""

    @property
    def has_port(self) -> bool:
        """Whether this backend talks to an OHC on a serial port."""
        return self.kind != "sim"

    def open(self, notify: Callable[[str], None], port: str | None = None) -> Backend:
        """The backend on ``port`` (None: the last one chosen)."""
        if port is not None:
            self.port = port
        options = {**self.options, "registry": self.registry, "notify": notify}
        if self.has_port and self.port is not None:
            options["port"] = self.port
        backend = backend_class(self.kind)(**options)
        if self.has_port:
            self.port = backend.port
        return backend

    def close(self) -> None:
        """Close the lab the panel started, if any."""
        if self.lab is not None:
            self.lab.close()


def sim_connector(
    robots: int, seed: int, time_scale: float, registry: ProgramRegistry
) -> Connector:
    """The simulated swarm, paced at ``time_scale`` and filmed by the virtual camera."""
    from sim_backend.world.config import WorldConfig

    options = {
        "world": WorldConfig(robots=robots, seed=seed),
        "paced": True,
        "time_scale": time_scale,
        "tracked": True,
    }
    return Connector("sim", options, registry, description=f"sim: {robots} simulated robots")


def lab_connector(lab_file, calibration, registry: ProgramRegistry, *, lab=None) -> Connector:
    """The virtual backend on the lab described by ``lab_file`` (a LabFile); ``lab``: the
    virtual lab itself when the panel started it."""
    where = "started by the panel" if lab is not None else f"on {lab_file.port}"
    options = {"lab": lab_file, "calibration": calibration}
    return Connector("virtual", options, registry, lab_file.port, lab, f"virtual lab {where}")


def real_connector(
    port: str | None, camera: str, calibration, roster, time_scale: float, registry
) -> Connector:
    """The real backend: an OHC on ``port`` (None: the one attached) and ``camera``."""
    if roster is None:
        raise BackendError("the real backend needs --roster (which tag is on which robot)")
    options = {
        "camera": camera,
        "calibration": calibration,
        "roster": roster,
        "time_scale": time_scale,
    }
    return Connector("real", options, registry, port, description=f"real: camera {camera}")

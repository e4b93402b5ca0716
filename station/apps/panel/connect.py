"""Which backend the panel drives, how to (re)open it on a chosen port, and the ports to choose.

A ``Connector`` holds what the user named (a ``SwarmRequest``, read and checked by the one
opener) and opens it through that opener with the port the command line or the lab file
named (or the one FTDI OHC attached, as kilogui finds it), and again when the user chooses
another port in the page. The simulator has no port.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from ohc_protocol.ports import describe_port, is_ohc, serial_ports
from sim_backend.programs import ProgramRegistry
from station.backend import Backend, SimWorld, SwarmRequest, open_swarm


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
    """Opens the backend ``swarm`` names, through the one opener, on the port last chosen.

    ``world``: the simulated world (the sim backend); ``lab``: a virtual lab the panel
    started itself (``swarm`` names its lab file), closed with the panel.
    """

    swarm: SwarmRequest
    registry: ProgramRegistry
    world: SimWorld | None = None
    lab: Any = None
    port: str | None = field(init=False)

    def __post_init__(self) -> None:
        self.port = self.swarm.port_named  # None: the one OHC attached (or no OHC)

    @property
    def kind(self) -> str:
        """The backend's name."""
        return self.swarm.backend

    @property
    def has_port(self) -> bool:
        """Whether this backend talks to an OHC on a serial port."""
        return self.swarm.has_port

    @property
    def description(self) -> str:
        """Which swarm the panel drives, in one line."""
        if self.lab is not None:
            return "virtual lab started by the panel"
        return self.swarm.describe(self.world)

    def open(self, notify: Callable[[str], None], port: str | None = None) -> Backend:
        """The backend on ``port`` (None: the last one chosen)."""
        if port is not None:
            self.port = port
        chosen = {"port": self.port} if self.has_port and self.port is not None else {}
        backend = open_swarm(
            self.swarm, world=self.world, registry=self.registry, notify=notify, **chosen
        )
        if self.has_port:
            self.port = backend.port
        return backend

    def close(self) -> None:
        """Close the lab the panel started, if any."""
        if self.lab is not None:
            self.lab.close()


def panel_world(robots: int, seed: int) -> SimWorld:
    """The panel's simulated swarm: ``robots`` robots, filmed by the virtual camera and paced
    to the clock (a person watches it)."""
    from sim_backend.world.config import WorldConfig

    return SimWorld(world=WorldConfig(robots=robots, seed=seed), tracked=True, paced=True)

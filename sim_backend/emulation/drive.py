"""The live world's emulated robots: each robot's flash run on its own board, tick by tick.

A robot's board is loaded with its flash and EEPROM and reset to 0x0000 when the lab's
kilolib model starts its program (the first RUN after power-on, a RESET, a RUN after an
upload); it runs while the model says RUNNING and is held (its clock moved on, nothing
executed) otherwise. Each tick its ADC reads the robot's own light sensor and battery, and
its motor duties and LED become the robot's, and what it writes to EEPROM the lab's image
(read while it runs: the board owns a running robot's EEPROM). PIND0 reads high: the robots
sit off the charger. Not yet emulated (the next slices): IR (an
emulated robot neither sends nor hears), the bootloader and OHC images, the kilolib states
(the station's model keeps them), the IR receiver's and temperature ADC channels.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from sim_backend.world.config import TICKS_PER_SECOND

from .boards import FREQUENCY_HZ, Boards


def cycle_at(tick: int) -> int:
    """The board cycle at which world tick ``tick`` starts (8 MHz / 31 ticks a second)."""
    return tick * FREQUENCY_HZ // TICKS_PER_SECOND


@dataclass(frozen=True)
class EmulationSpeed:
    """How fast the boards ran: emulated seconds (lab time, and summed over robots) per wall
    second spent emulating."""

    robots: int
    running: int
    lab_s: float
    robot_s: float
    wall_s: float

    def as_dict(self) -> dict[str, float | int]:
        wall = max(self.wall_s, 1e-9)
        return {
            "robots": self.robots,
            "running": self.running,
            "emulated_lab_s": self.lab_s,
            "emulated_robot_s": self.robot_s,
            "wall_s": self.wall_s,
            "lab_s_per_wall_s": self.lab_s / wall if self.wall_s else 0.0,
            "robot_s_per_wall_s": self.robot_s / wall if self.wall_s else 0.0,
        }


class EmulatedRobots:
    """The boards of a swarm of ``n`` robots and their speed counters."""

    def __init__(self, n: int) -> None:
        self.boards = Boards(n)
        self._wall_s = 0.0
        self._ticks = 0
        self._running = 0

    def close(self) -> None:
        self.boards.close()

    def start(self, rows: np.ndarray, flash: np.ndarray, eeprom: np.ndarray, tick: int) -> None:
        """Load robots ``rows`` with their flash and EEPROM, reset, at the start of ``tick``."""
        self.boards.load(rows, flash, eeprom, cycle_at(tick))

    def step(
        self,
        tick: int,
        running: np.ndarray,
        light: np.ndarray,
        battery: np.ndarray,
        eeprom: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Run tick ``tick`` of the ``running`` robots with these ADC levels; their motor
        duties (n, 2) and LED levels (n, 3) at the tick's end. What their programs wrote to
        EEPROM is copied into their rows of ``eeprom`` (the lab's images, n x 1024)."""
        boards = self.boards
        active = running & boards.loaded
        self._running = int(active.sum())
        boards.set_inputs(light, battery)
        began = time.perf_counter()
        boards.run(active, cycle_at(tick + 1))
        if active.any():
            self._wall_s += time.perf_counter() - began
            self._ticks += 1
            boards.eeproms_into(active, eeprom)
        return boards.outputs()

    def speed(self) -> EmulationSpeed:
        return EmulationSpeed(
            robots=self.boards.n,
            running=self._running,
            lab_s=self._ticks / TICKS_PER_SECOND,
            robot_s=self.boards.executed_cycles / FREQUENCY_HZ,
            wall_s=self._wall_s,
        )

"""The controller interface: what a robot program for the simulated Kilobot world implements.

A controller drives every robot of every Monte-Carlo run at once. Arrays are shaped
(runs, robots, ...). Like kilolib's ``loop()``, ``step`` runs once per loop: once per
kilo_tick (31 per second) under our rules, once per 0.02 s step under Kilombo's, where
several loops see the same ``tick``; it sees only what a Kilobot can sense, never positions:

``reset(robots)``
    called once before tick 0 with a ``Robots`` description: each robot's ``uid`` and its
    motor ``calibration`` (turn_left, turn_right, straight_left, straight_right, 0..255),
    and one numpy Generator per run for the program's own random choices. A controller keeps
    its state in arrays of its own, shaped (runs, robots, ...).

``step(tick, sensing) -> Action``
    ``sensing.light``: get_ambientlight(), int16 0..1023 per robot, sensed at the start of
    the tick; ``sensing.inbox_*``: the messages each robot received this tick (CRC already
    checked, as kilolib does): ``inbox_count`` (runs, robots), ``inbox_data`` (runs, robots,
    K, 9) uint8, ``inbox_type`` (runs, robots, K) uint8, ``inbox_distance`` (runs, robots, K)
    int16 = estimate_distance() in mm. The returned ``Action`` holds the motor values
    (runs, robots, 2) uint8 (left, right), the outgoing message (9 data bytes and a type) that
    the world offers on the robot's next transmit slot when ``transmit`` is set, and a small
    integer ``state`` per robot for displays and trajectories (its search state).

A controller may also provide ``fused_runner()`` returning ``(kernel, state, params)`` for
the world's compiled multi-tick loop (the built-in controllers do, for speed): ``kernel`` is
a numba function ``kernel(tick, r, i, light, inbox_count, inbox_data, inbox_type,
inbox_distance, state, params, uid, calibration, motors, message) -> (transmit, state_code,
message_type)`` that updates robot i of run r in place (its motors and message rows). The
world falls back to calling ``step`` every tick; the two paths must give identical results.

A controller in C (sim_backend/native) provides ``c_runner(buffers)`` instead: given the
world's per-tick arrays (``TickBuffers``), it returns a ``CRunner`` whose C entry points the
world calls once per run per tick, between sensing and motion, inside its compiled loop.

Two optional hooks serve programs that do more than move and talk (the station's own): after
each ``step`` the virtual lab asks ``eeprom_writes()`` for the bytes the program wrote to its
robots' EEPROMs that tick (``EepromWrites``: run, robot, address, value per byte; the lab
stores them in the robots' EEPROM images, which kilolib reads at the next start) and
``debug_lines()`` for the text lines the robots printed on their debug serial port
(``DebugLines``: run, robot, text; the lab forwards the lines of a wired robot).

A minimal program, every robot driving straight and saying its uid::

    class Straight(Controller):
        def reset(self, robots):
            self.robots = robots
        def step(self, tick, sensing):
            runs, n = sensing.light.shape
            cal = self.robots.calibration
            message = np.zeros((runs, n, 9), np.uint8)
            message[..., 0] = self.robots.uid & 255
            return Action(motors=cal[..., 2:4], message=message,
                          message_type=np.zeros((runs, n), np.uint8),
                          transmit=np.ones((runs, n), bool), state=np.zeros((runs, n), np.int8))
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ohc_protocol.messages import MessageType

MSG_TYPE_NORMAL = int(MessageType.NORMAL)


@dataclass(frozen=True)
class Robots:
    """What a program knows about its robots before it starts."""

    uid: np.ndarray  # (runs, robots) int32
    calibration: (
        np.ndarray
    )  # (runs, robots, 4) uint8: turn_left, turn_right, straight_left, straight_right
    rngs: tuple[np.random.Generator, ...]  # one per run, for the program's own choices
    tx_phase: np.ndarray | None = None  # (runs, robots) int64: a robot sends when
    tx_period: int = 16  # (tick - tx_phase) % tx_period == 0 and it offered a message

    @property
    def shape(self) -> tuple[int, int]:
        """(runs, robots)."""
        return self.uid.shape


@dataclass(frozen=True)
class Sensing:
    """What every robot senses at the start of one tick."""

    light: np.ndarray  # (runs, robots) int16
    inbox_count: np.ndarray  # (runs, robots) int16
    inbox_data: np.ndarray  # (runs, robots, K, 9) uint8
    inbox_type: np.ndarray  # (runs, robots, K) uint8
    inbox_distance: np.ndarray  # (runs, robots, K) int16, mm
    # The raw IR readings kilolib's distance_measurement_t holds, where the world models
    # them (the virtual lab's physical robots); None elsewhere.
    inbox_low_gain: np.ndarray | None = None  # (runs, robots, K) int16, 0..1023
    inbox_high_gain: np.ndarray | None = None


@dataclass(frozen=True)
class Action:
    """What every robot does in one tick."""

    motors: np.ndarray  # (runs, robots, 2) uint8: left, right
    message: np.ndarray  # (runs, robots, 9) uint8
    message_type: np.ndarray  # (runs, robots) uint8
    transmit: np.ndarray  # (runs, robots) bool: offer the message on the next slot
    state: np.ndarray  # (runs, robots) int8: search state for displays


@dataclass(frozen=True)
class TickBuffers:
    """The world's arrays that a C runner reads and writes in place (shapes as in Sensing)."""

    light: np.ndarray
    inbox_count: np.ndarray
    inbox_data: np.ndarray
    inbox_type: np.ndarray
    inbox_distance: np.ndarray
    inbox_crc: np.ndarray | None  # (runs, robots, K) int64: each message's CRC as received
    motors: np.ndarray  # (runs, robots, 2) uint8
    message: np.ndarray  # (runs, robots, 9) uint8
    message_type: np.ndarray  # (runs, robots) uint8
    transmit: np.ndarray  # (runs, robots) bool
    state: np.ndarray  # (runs, robots) int8
    x_mm: np.ndarray  # (runs, robots) float64, as at the start of the tick
    y_mm: np.ndarray
    cos_theta: np.ndarray
    sin_theta: np.ndarray
    tx_phase: np.ndarray  # (runs, robots) int64
    tx_period: int
    sensor_offset_mm: np.ndarray  # shape (1,) float64


@dataclass(frozen=True)
class CRunner:
    """A compiled program's entry points ``void f(const void *io, int64 run, int64 tick)``.

    ``step[c]`` runs every robot of a run for one tick, ``after_motion[c]`` (0: none) runs
    after the world moved them; ``c`` is the library copy that serves the run
    (``copy_of_run``). ``io`` is the int64 block whose address the functions get.
    """

    step: np.ndarray  # int64 function addresses, one per library copy
    after_motion: np.ndarray  # int64 function addresses (0: none)
    io: np.ndarray  # int64
    copy_of_run: np.ndarray  # (runs,) int64
    keep: tuple = ()  # the objects io points into, kept alive with it


@dataclass(frozen=True)
class EepromWrites:
    """Bytes written to EEPROM in one tick: arrays (k,) of run, robot, address and value."""

    run: np.ndarray  # int64
    robot: np.ndarray  # int64
    address: np.ndarray  # int64, 0..1023
    value: np.ndarray  # uint8

    def __len__(self) -> int:
        return int(self.robot.size)


@dataclass(frozen=True)
class DebugLines:
    """Lines printed on the robots' debug serial ports in one tick (without line endings)."""

    run: np.ndarray  # int64 (k,)
    robot: np.ndarray  # int64 (k,)
    text: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.text)


def robot_seeds(rngs, n: int) -> np.ndarray:
    """(runs, robots, 2) uint64 seeds from each run's generator: kilolib's rand_hard() per
    robot, and one rand_soft() seed per run that its robots share (the native runtime's, and
    a vectorised program's that draws as its C twin does)."""
    seeds = np.empty((len(rngs), n, 2), np.uint64)
    for r, rng in enumerate(rngs):
        seeds[r, :, 0] = rng.integers(0, 2**63, n, dtype=np.int64).astype(np.uint64)
        seeds[r, :, 1] = np.uint64(rng.integers(0, 2**32))
    return seeds


class Controller(ABC):
    """A vectorised robot program; see the module docstring for the contract."""

    name: str = "controller"
    state_names: tuple[str, ...] = ()  # what the codes of ``Action.state`` mean, for displays

    @abstractmethod
    def reset(self, robots: Robots) -> None:
        """Set every robot's program state before tick 0."""

    @abstractmethod
    def step(self, tick: int, sensing: Sensing) -> Action:
        """One kilo_tick of every robot: sensing in, motor values and messages out."""

    def fused_runner(self):
        """A compiled multi-tick runner, or None to be stepped tick by tick."""
        return None

    def c_runner(self, buffers: TickBuffers) -> CRunner | None:
        """C entry points over the world's arrays, or None (not a C program)."""
        return None

    def success(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Declared success per robot and its tick (-1 if none), if the program declares it."""
        return None

    def eeprom_writes(self) -> EepromWrites | None:
        """The EEPROM bytes written in the last ``step``, or None (this program writes none)."""
        return None

    def debug_lines(self) -> DebugLines | None:
        """The debug serial lines printed in the last ``step``, or None."""
        return None

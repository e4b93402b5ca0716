"""NativeController: a kilolib program in C, run on the host by the runtime, as a Controller.

Each robot runs the program as on its own ATmega: main() once at reset (after kilo_init reads
the robot's EEPROM, which holds the world's uid and motor values), setup() at the start of its
first tick, then loop() once per tick. Per tick the runtime calls kilo_message_tx_success when the
robot's last message went out at its slot, kilo_message_rx for each message the world
delivered (distance measurements carry the world's estimate in mm in both readings, so
estimate_distance() returns it), loop(), and kilo_message_tx when the next tick is the
robot's transmit slot (a message with a wrong CRC is not sent: every receiver would drop it).
get_ambientlight() is the world's reading of the tick, or Kilombo's lighting callback;
rand_hard() comes from a per-robot stream and rand_soft() starts from a per-run seed that the
run's robots share (like robots that all start from kilolib's fixed seed), both drawn from the
run's generator; delay() moves the robot's clock on in whole ticks and loop() waits for it.

The LED colour is the robot's display state: ``colour_states`` maps RGB codes (0..63) to
state codes (unmapped: -1; without a map the state is the colour), and a robot whose state is
``success_state`` has declared success since the tick it took that colour.
"""

from __future__ import annotations

import ctypes
import json
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numba
import numpy as np

from ohc_protocol.kilolib import (
    EEPROM_ERASED,
    EEPROM_SIZE,
    EEPROM_STRAIGHT_LEFT,
    EEPROM_STRAIGHT_RIGHT,
    EEPROM_TURN_LEFT,
    EEPROM_TURN_RIGHT,
    EEPROM_UID,
)
from ohc_protocol.messages import DATA_BYTES
from sim_backend.controllers.interface import (
    Action,
    Controller,
    CRunner,
    Robots,
    Sensing,
    TickBuffers,
    robot_seeds,
)
from sim_backend.native.build import Library, NativeBuildError, load_program
from sim_backend.world.ccall import c_step_runs

COLOURS = 64
NOMINAL_VOLTAGE = 700  # ADC counts, about 4.1 V (716 at 4.2 V)
USERDATA_ALIGN = 16
TEXT_LIMIT = 1 << 16
DEBUG_RECORD = struct.Struct("<qiiii")  # runtime/driver.c kh_record_t: tick, run, robot, length
# kh_io_t (runtime/kilo_host.h): the order of its 8-byte fields.
IO_FIELDS = (
    "runs", "robots", "inbox_k", "period", "phase", "light", "inbox_count", "inbox_data",
    "inbox_type", "inbox_dist", "inbox_crc", "motors", "out_msg", "out_type", "offers", "state", "x", "y",
    "cos_theta", "sin_theta", "sensor_offset", "images", "image_size", "userdata",
    "userdata_stride", "eeprom", "seeds", "success_tick", "colour_state", "success_state",
    "voltage", "halted",
)  # fmt: skip


def led_name(colour: int) -> str:
    """A display name of an RGB code: its channels, e.g. ``led 0 1 0`` (dim green)."""
    return f"led {colour & 3} {colour >> 2 & 3} {colour >> 4 & 3}"


LED_STATE_NAMES = tuple(led_name(c) for c in range(COLOURS))


@dataclass(frozen=True)
class DebugLine:
    """Text a robot printed (its debug serial port), with the tick, run and robot index."""

    tick: int
    run: int
    robot: int
    text: str


def _address(array: np.ndarray | None) -> int:
    if array is None:
        return 0
    if not array.flags.c_contiguous:
        raise ValueError("the runtime needs C-contiguous arrays")
    return array.ctypes.data


def initial_eeproms(uid: np.ndarray, calibration: np.ndarray) -> np.ndarray:
    """EEPROMs (runs, robots, 1024) as the world's robots hold them: uid and motor values."""
    runs, n = uid.shape
    eeprom = np.full((runs, n, EEPROM_SIZE), EEPROM_ERASED, np.uint8)
    uid16 = uid.astype(np.uint16)
    eeprom[..., EEPROM_UID] = uid16 & 0xFF
    eeprom[..., EEPROM_UID + 1] = uid16 >> 8
    for k, address in enumerate(
        (EEPROM_TURN_LEFT, EEPROM_TURN_RIGHT, EEPROM_STRAIGHT_LEFT, EEPROM_STRAIGHT_RIGHT)
    ):
        eeprom[..., address] = calibration[..., k]
    return eeprom


class NativeController(Controller):
    """A C kilolib program (``source_path``, compile-time ``options``) for every robot."""

    def __init__(
        self,
        source_path: str | Path,
        options: Mapping[str, object] | None = None,
        *,
        colour_states: Mapping[int, int] | None = None,
        success_state: int | None = None,
        voltage: int = NOMINAL_VOLTAGE,
        name: str | None = None,
    ) -> None:
        self.source = Path(source_path)
        self.options = dict(options or {})
        self.name = name or self.source.stem
        self.state_names = LED_STATE_NAMES  # the state is the LED colour unless mapped
        self.colour_state = None
        if colour_states is not None:
            self.colour_state = np.full(COLOURS, -1, np.int8)
            for colour, state in colour_states.items():
                if not 0 <= int(colour) < COLOURS:
                    raise NativeBuildError(f"LED colour {colour} is not an RGB code 0..63")
                self.colour_state[int(colour)] = state
        self.success_state = -1 if success_state is None else int(success_state)
        self.voltage = int(voltage)
        self.libraries: list[Library] = []

    # -- set-up ---------------------------------------------------------------------------

    def reset(self, robots: Robots) -> None:
        """Load the program (one library copy per worker thread) and boot every robot."""
        runs, n = robots.shape
        copies = max(1, min(runs, numba.get_num_threads()))
        self.libraries = load_program(self.source, self.options, copies)
        self.copy_of_run = (np.arange(runs, dtype=np.int64) * len(self.libraries)) // runs
        self._allocate(runs, n)
        self.eeprom = initial_eeproms(robots.uid, robots.calibration)
        self.seeds = robot_seeds(robots.rngs, n)
        self.tx_phase = (
            None if robots.tx_phase is None else np.ascontiguousarray(robots.tx_phase, np.int64)
        )
        self.tx_period = robots.tx_period
        self._own = self._own_buffers(runs, n)
        self._own_io = self._io(self._own)
        self._own_step = np.array([lib.step for lib in self.libraries], np.int64)
        self._boot()

    def _allocate(self, runs: int, n: int) -> None:
        """Every robot's image (as its library copy loaded it), user data and outputs."""
        self.images = np.zeros((runs, n, len(self.libraries[0].pristine)), np.uint8)
        for c, library in enumerate(self.libraries):
            self.images[self.copy_of_run == c] = np.frombuffer(library.pristine, np.uint8)
        userdata = self.libraries[0].userdata_size
        self.userdata_stride = -(-userdata // USERDATA_ALIGN) * USERDATA_ALIGN if userdata else 0
        self.userdata = np.zeros((runs, n, self.userdata_stride), np.uint8) if userdata else None
        self.success_tick = np.full((runs, n), -1, np.int64)
        self.halted = np.zeros((runs, n), np.uint8)

    def _boot(self) -> None:
        """main() of every robot, each run by its library copy."""
        for c, library in enumerate(self.libraries):
            rows = np.flatnonzero(self.copy_of_run == c)
            reset = library.function(
                "kh_reset_runs", None, ctypes.c_void_p, ctypes.c_int64, ctypes.c_int64
            )
            reset(self._own_io.ctypes.data, int(rows[0]), int(rows[-1]) + 1)

    def _own_buffers(self, runs: int, n: int) -> TickBuffers:
        """Arrays for stepping without a world (``step``): inputs copied in, outputs out."""
        return TickBuffers(
            light=np.zeros((runs, n), np.int16),
            inbox_count=np.zeros((runs, n), np.int16),
            inbox_data=np.zeros((runs, n, 1, DATA_BYTES), np.uint8),
            inbox_type=np.zeros((runs, n, 1), np.uint8),
            inbox_distance=np.zeros((runs, n, 1), np.int16),
            inbox_crc=None,
            motors=np.zeros((runs, n, 2), np.uint8),
            message=np.zeros((runs, n, DATA_BYTES), np.uint8),
            message_type=np.zeros((runs, n), np.uint8),
            transmit=np.zeros((runs, n), np.bool_),
            state=np.zeros((runs, n), np.int8),
            x_mm=None,
            y_mm=None,
            cos_theta=None,
            sin_theta=None,
            tx_phase=self.tx_phase,
            tx_period=self.tx_period,
            sensor_offset_mm=np.zeros(1),
        )

    def _io(self, b: TickBuffers) -> np.ndarray:
        """The kh_io_t block over buffers ``b`` and this controller's per-robot storage."""
        runs, n = self.images.shape[:2]
        values = {
            "runs": runs,
            "robots": n,
            "inbox_k": b.inbox_type.shape[-1],
            "period": b.tx_period,
            "phase": _address(b.tx_phase),
            "light": _address(b.light),
            "inbox_count": _address(b.inbox_count),
            "inbox_data": _address(b.inbox_data),
            "inbox_type": _address(b.inbox_type),
            "inbox_dist": _address(b.inbox_distance),
            "inbox_crc": _address(b.inbox_crc),
            "motors": _address(b.motors),
            "out_msg": _address(b.message),
            "out_type": _address(b.message_type),
            "offers": _address(b.transmit),
            "state": _address(b.state),
            "x": _address(b.x_mm),
            "y": _address(b.y_mm),
            "cos_theta": _address(b.cos_theta),
            "sin_theta": _address(b.sin_theta),
            "sensor_offset": _address(b.sensor_offset_mm),
            "images": _address(self.images),
            "image_size": self.images.shape[2],
            "userdata": _address(self.userdata),
            "userdata_stride": self.userdata_stride,
            "eeprom": _address(self.eeprom),
            "seeds": _address(self.seeds),
            "success_tick": _address(self.success_tick),
            "colour_state": _address(self.colour_state),
            "success_state": self.success_state,
            "voltage": self.voltage,
            "halted": _address(self.halted),
        }
        return np.array(
            [v - 2**64 if v >= 2**63 else v for v in (values[f] for f in IO_FIELDS)], np.int64
        )

    # -- running --------------------------------------------------------------------------

    def c_runner(self, buffers: TickBuffers) -> CRunner:
        """Entry points over the world's arrays: the world calls them per run per tick."""
        self._require_reset()
        after = [
            lib.after_motion if lib.function("kh_has_obstacles", ctypes.c_int64)() else 0
            for lib in self.libraries
        ]
        return CRunner(
            step=np.array([lib.step for lib in self.libraries], np.int64),
            after_motion=np.array(after, np.int64),
            io=self._io(buffers),
            copy_of_run=self.copy_of_run,
            keep=(buffers, self),
        )

    def step(self, tick: int, sensing: Sensing) -> Action:
        """One tick without a world's arrays: positions are unknown (no lighting callback)."""
        self._require_reset()
        own = self._own
        k = sensing.inbox_type.shape[-1]
        if own.inbox_type.shape[-1] != k:
            runs, n = own.light.shape
            own = self._own = TickBuffers(
                **{
                    **own.__dict__,
                    "inbox_data": np.zeros((runs, n, k, DATA_BYTES), np.uint8),
                    "inbox_type": np.zeros((runs, n, k), np.uint8),
                    "inbox_distance": np.zeros((runs, n, k), np.int16),
                }
            )
            self._own_io = self._io(own)
        own.light[:] = sensing.light
        own.inbox_count[:] = sensing.inbox_count
        own.inbox_data[:] = sensing.inbox_data
        own.inbox_type[:] = sensing.inbox_type
        own.inbox_distance[:] = sensing.inbox_distance
        c_step_runs(self._own_step, self._own_io.ctypes.data, self.copy_of_run, tick)
        return Action(
            motors=own.motors.copy(),
            message=own.message.copy(),
            message_type=own.message_type.copy(),
            transmit=own.transmit.copy(),
            state=own.state.copy(),
        )

    def _require_reset(self) -> None:
        if not self.libraries:
            raise NativeBuildError(f"program {self.name!r}: reset(robots) it first")

    # -- what the robots did ----------------------------------------------------------------

    def success(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Declared success (the success state's colour) per robot and since which tick."""
        if self.success_state < 0:
            return None
        return self.success_tick >= 0, self.success_tick.copy()

    def debug_output(self) -> list[DebugLine]:
        """What the robots printed since the last call, in order per library copy."""
        lines = []
        for library in self.libraries:
            size = library.function("kh_debug_size", ctypes.c_int64)()
            if not size:
                continue
            raw = ctypes.create_string_buffer(size)
            library.function("kh_debug_take", None, ctypes.c_void_p)(raw)
            data, offset = raw.raw, 0
            while offset < size:
                tick, run, robot, length, _ = DEBUG_RECORD.unpack_from(data, offset)
                offset += DEBUG_RECORD.size
                text = data[offset : offset + length].decode("utf-8", "replace")
                offset += length
                lines.append(DebugLine(int(tick), int(run), int(robot), text))
        return lines

    def _text(self, entry: str, run: int, robot: int) -> str | None:
        self._require_reset()
        n = self.images.shape[1]
        library = self.libraries[self.copy_of_run[run]]
        fn = library.function(
            entry, ctypes.c_int64, ctypes.c_void_p, ctypes.c_int64, ctypes.c_void_p, ctypes.c_int64
        )
        buffer = ctypes.create_string_buffer(TEXT_LIMIT)
        length = fn(self._own_io.ctypes.data, run * n + robot, buffer, TEXT_LIMIT)
        return None if length < 0 else buffer.value.decode("utf-8", "replace")

    def botinfo(self, run: int, robot: int) -> str | None:
        """Kilombo's botinfo text of one robot (None if the program has no botinfo callback)."""
        return self._text("kh_botinfo", run, robot)

    def json_state(self, run: int, robot: int) -> Any:
        """Kilombo's json_state of one robot, parsed (None if the program has none)."""
        text = self._text("kh_json_state", run, robot)
        return None if text is None else json.loads(text)


def c_program(
    source: str | Path,
    defines: Mapping[str, object] | None = None,
    name: str | None = None,
    colour_states: Mapping[int, int] | None = None,
    success_state: int | None = None,
    state_names: tuple[str, ...] | None = None,
) -> NativeController:
    """A C program as program bundles make it (``defines``: its compile-time options;
    ``colour_states``: its state code by LED colour, the states named by ``state_names``)."""
    controller = NativeController(
        source, defines, colour_states=colour_states, success_state=success_state, name=name
    )
    if state_names is not None:
        controller.state_names = tuple(state_names)
    return controller

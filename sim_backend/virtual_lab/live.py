"""The live world: the virtual robots' kilolib state machine joined to a Kilobot world (one run).

Robots act by their kilolib state, tick by tick (31 per second):
- RUNNING runs the program in the robot's flash: the controller of the registered program
  whose image hashes the same (``sim_backend.programs``), trailing pages all 0x00 or all 0xFF
  aside (kilogui announces a page more than an image of whole pages has); robots holding
  different programs each run their own; an image the registry does not know (or an erased flash) runs nothing.
  The controller is reset when the program starts (setup() on the first RUN after power-on,
  a RESET or an upload), not on a RUN after a pause (see ``cohorts.py``);
- MOVING (the CALIB modes, READUID) drives the motors with the message's values, as kilolib's
  MOVING state does (``Swarm.motors``); the motors' 15 ms spin-up is below one tick and left out;
- every other state (IDLE, paused, SLEEPING, BOOTLOADER, BATTERY, CHARGING) keeps the motors off.

User messages from the OHC (types below 0x80) reach the programs as kilolib's message_rx
hands them over: in the inbox of the next tick, after the robots' own messages, at the
shortest distance (the OHC's strong signal from above). What a program writes to EEPROM
goes into the robots' EEPROM images (read at the next program start); what it prints on its
debug serial port goes to ``on_debug_line(row, t_s, text)`` when that is set.

With ``truths`` the robots are physical ones: their motors respond by the truths (the world's
motor profiles are set from them), the world senses ideally (exact light, every message within
the truths' range with its true distance) and ``senses.py`` turns that into each robot's
readings. Without truths the world is the configured one, with the factory calibration its
motion preset gives written to the robots' EEPROM.

With ``emulate`` every robot's RUNNING is its flash run on an emulated ATmega328P, whatever
the image (``sim_backend.emulation``): the board is loaded and reset to 0x0000 when the
program starts, its ADC reads the robot's light sensor and battery, its motor duties and LED
are the robot's. Emulated robots neither send nor hear IR messages yet.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from ohc_protocol.messages import DATA_BYTES
from ohc_protocol.program import MAX_PROGRAM_BYTES
from sim_backend.controllers.interface import Action, Controller, Robots, Sensing
from sim_backend.emulation.drive import EmulatedRobots
from sim_backend.programs import ProgramRegistry
from sim_backend.world.config import TICKS_PER_SECOND, WorldConfig
from sim_backend.world.errors import WorldRunError
from sim_backend.world.world import World

from . import bootloader as bl
from . import eeprom as ee
from .cohorts import Cohort
from .robot_senses import Senses
from .states import BOOTLOADER, RUNNING
from .swarm import Swarm
from .truths import MIN_DISTANCE_MM, PhysicalTruths

DebugSink = Callable[[int, float, str], None]
OHC_READING = 1023  # the OHC's IR from above saturates both gains

WAKE_INTERVAL_S = 8.0
EPSILON_TICKS = 1e-9  # so that t_s = k / 31 reaches tick k despite rounding


class LiveWorld:
    """A kilolib swarm in a Kilobot world: ``receive`` IR messages, ``advance_to`` a lab time.

    ``world_config`` sets the arena, light field, formation (placement, from its seed) and,
    without truths, motion and comms; its robot count is that of ``uids``. ``poses``
    (robots, 3) places the robots explicitly (x_mm, y_mm, theta_rad). ``seed`` seeds the
    robots' sensor noise, IR losses and the programs' own random choices. ``swarm`` is the
    virtual OHC's swarm when the lab runs one (default: a fresh one with factory EEPROMs).
    Not thread-safe: the virtual lab holds its lock around every call.
    """

    def __init__(
        self,
        world_config: WorldConfig,
        uids: Sequence[int],
        registry: ProgramRegistry,
        *,
        poses: np.ndarray | None = None,
        truths: PhysicalTruths | None = None,
        seed: int = 0,
        swarm: Swarm | None = None,
        emulate: bool = False,
    ) -> None:
        uid_array = np.asarray(uids, dtype=np.uint16)
        n = uid_array.size
        if swarm is None:
            swarm = Swarm(uid_array, np.random.default_rng([int(seed), 0]), WAKE_INTERVAL_S)
        if swarm.n != n or not np.array_equal(ee.read_uid(swarm.eeprom), uid_array):
            raise WorldRunError("LiveWorld: the swarm's uids differ from the uids given")
        if truths is not None and truths.robots != n:
            raise WorldRunError(f"LiveWorld: truths for {truths.robots} robots, {n} uids given")
        self.swarm = swarm
        self.registry = registry
        self.truths = truths
        self.seed = int(seed)
        self.world = World(_physical(world_config, n, truths), 1, poses=poses)
        if truths is not None:
            self.world.profiles[0] = truths.motor_table
            swarm.voltage[:] = truths.battery_adc
        else:
            _install_calibration(swarm, self.world.calibration[0])
        self._senses = None if truths is None else Senses(truths, self.seed)
        # The distance tables each robot runs with (kilo_init reads them from EEPROM).
        self.ir_low = ee.read_table(swarm.eeprom, ee.IR_LOW)
        self.ir_high = ee.read_table(swarm.eeprom, ee.IR_HIGH)
        self._cohorts: list[Cohort] = []
        self._setups = swarm.setups.copy()
        self._ohc_inbox: list[tuple[np.ndarray, np.ndarray, int]] = []  # (robots, data, type)
        self.on_debug_line: DebugSink | None = None
        self.emulated: EmulatedRobots | None = EmulatedRobots(n) if emulate else None
        self.world.attach(_KilolibDrive(self))

    def close(self) -> None:
        """Free the emulated boards (if any). Idempotent."""
        if self.emulated is not None:
            self.emulated.close()

    # ----- time ----------------------------------------------------------------------------
    @property
    def tick(self) -> int:
        """World ticks stepped so far (31 per lab second)."""
        return self.world.tick

    @property
    def t_s(self) -> float:
        """The lab time of the world's state, ``tick / 31`` s."""
        return self.world.tick / TICKS_PER_SECOND

    def advance_to(self, t_s: float) -> int:
        """Step the world step by step up to tick floor(t_s * 31) (a timed step is less than
        a tick); returns the ticks advanced."""
        target = math.floor(t_s * TICKS_PER_SECOND + EPSILON_TICKS)
        before = self.world.tick
        while self.world.tick < target:
            self.world.step()
        return max(0, self.world.tick - before)

    def receive(self, message: bytes, mask: np.ndarray, t_s: float) -> None:
        """The robots in ``mask`` hear the OHC's 12-byte IR ``message`` at lab time ``t_s``."""
        self.advance_to(t_s)
        if message[9] < 0x80 and mask.any():
            to_programs = mask & (self.swarm.state != BOOTLOADER)
            data = np.frombuffer(bytes(message[:9]), dtype=np.uint8)
            self._ohc_inbox.append((to_programs, data, int(message[9])))
        self.swarm.receive(message, mask, t_s)

    def install(self, image: bytes, mask: np.ndarray | None = None) -> None:
        """Put ``image`` in the flash of the robots in ``mask`` (all by default) as a completed
        upload leaves it: padded to whole pages, and the program started (IDLE)."""
        swarm = self.swarm
        mask = np.ones(swarm.n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if not 0 < len(image) <= MAX_PROGRAM_BYTES:
            raise WorldRunError(
                f"an image is 1 to {MAX_PROGRAM_BYTES} bytes (220 pages), got {len(image)}"
            )
        pages = -(-len(image) // bl.PAGE_BYTES)
        padded = bytes(image).ljust(pages * bl.PAGE_BYTES, b"\0")
        swarm.flash[mask] = 0xFF
        swarm.flash[np.ix_(mask, np.arange(len(padded)))] = np.frombuffer(padded, np.uint8)
        swarm.program_pages[mask] = pages
        swarm.start_program(mask)

    # ----- what is there to see ------------------------------------------------------------
    def poses(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every robot's pose now: x_mm, y_mm, theta_rad (robots,) arrays (copies)."""
        w = self.world
        return w.x[0].copy(), w.y[0].copy(), w.th[0].copy()

    def true_light(self) -> np.ndarray:
        """The real-valued light field at every robot's centre (robots,)."""
        return self.world.true_light()[0]

    def program_names(self) -> list[str | None]:
        """Per robot, the registered program its flash holds (what RUNNING runs), else None."""
        return [None if b is None else b.name for b in self._flash_bundles()]

    def unknown_images(self) -> np.ndarray:
        """Robots (robots,) bool whose flash holds an uploaded image the registry does not know."""
        if self.emulated is not None:  # every image runs
            return np.zeros(self.swarm.n, dtype=bool)
        known = np.array([b is not None for b in self._flash_bundles()], dtype=bool)
        return (self.swarm.program_pages > 0) & ~known

    def success(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Declared success (robots,) bool and its world tick (-1 if none), or None when no
        program started since declares success."""
        done = np.zeros(self.swarm.n, dtype=bool)
        ticks = np.full(self.swarm.n, -1, dtype=np.int64)
        declared = False
        for cohort in self._cohorts:
            result = cohort.success()
            if result is None:
                continue
            declared = True
            members = cohort.members[cohort.alive]
            done[members] = result[0][cohort.alive]
            ticks[members] = result[1][cohort.alive]
        return (done, ticks) if declared else None

    def _flash_bundles(self):
        return [self._flash_bundle(i) for i in range(self.swarm.n)]

    def _flash_bundle(self, row: int):
        """The registered program robot ``row``'s flash holds (trailing blank pages aside)."""
        for digest in self.swarm.program_hashes(row):
            bundle = self.registry.by_hash(digest)
            if bundle is not None:
                return bundle
        return None

    # ----- one tick --------------------------------------------------------------------------
    def _decide(self, tick: int, sensing: Sensing) -> Action:
        """What every robot does this tick, by its kilolib state (see the module docstring)."""
        swarm = self.swarm
        swarm.finish_setup()
        self._start_programs(tick)
        n = swarm.n
        motors = swarm.motors()[None]
        message = np.zeros((1, n, DATA_BYTES), np.uint8)
        message_type = np.zeros((1, n), np.uint8)
        transmit = np.zeros((1, n), np.bool_)
        state = np.zeros((1, n), np.int8)
        ohc, self._ohc_inbox = self._ohc_inbox, []
        if self.emulated is not None:
            running = swarm.state == RUNNING
            light = self._sensed(sensing).light[0]
            duties, led = self.emulated.step(tick, running, light, swarm.voltage, swarm.eeprom)
            motors[0, running] = duties[running]
            swarm.led[running] = led[running]
        if self._cohorts:
            running = swarm.state == RUNNING
            ohc = [(robots & running, data, kind) for robots, data, kind in ohc]
            sensing = _with_ohc_messages(self._sensed(sensing), ohc)
            for cohort in self._cohorts:
                active = cohort.step(tick, running, sensing)
                rows = cohort.members[active]
                motors[0, rows] = cohort.motors[0, active]
                message[0, rows] = cohort.message[0, active]
                message_type[0, rows] = cohort.message_type[0, active]
                transmit[0, rows] = cohort.transmit[0, active]
                state[0, rows] = cohort.state[0, active]
                if (shown := cohort.leds(active)) is not None:
                    swarm.led[rows] = shown
                self._side_effects(cohort, tick)
        return Action(
            motors=motors,
            message=message,
            message_type=message_type,
            transmit=transmit,
            state=state,
        )

    def _side_effects(self, cohort: Cohort, tick: int) -> None:
        """Store a cohort's EEPROM writes; hand its debug lines to ``on_debug_line``."""
        if cohort.eeprom is not None:
            rows, addresses, values = cohort.eeprom
            self.swarm.eeprom[rows, addresses] = values
        if cohort.lines is not None and self.on_debug_line is not None:
            rows, texts = cohort.lines
            t_s = tick / TICKS_PER_SECOND
            for row, text in zip(rows, texts, strict=True):
                self.on_debug_line(int(row), t_s, text)

    def _sensed(self, sensing: Sensing) -> Sensing:
        """What the robots' own sensors report (the truths' layer), or the world's sensing."""
        if self._senses is None:
            return sensing
        return self._senses.apply(sensing, self.ir_low, self.ir_high)

    def _start_programs(self, tick: int) -> None:
        """Robots whose setup() ran since the last tick start the program in their flash."""
        swarm = self.swarm
        started = swarm.setups != self._setups
        if not started.any():
            return
        self._setups = swarm.setups.copy()
        rows = np.flatnonzero(started)
        self.ir_low[rows] = ee.read_table(swarm.eeprom[rows], ee.IR_LOW)
        self.ir_high[rows] = ee.read_table(swarm.eeprom[rows], ee.IR_HIGH)
        if self.emulated is not None:
            self.emulated.start(rows, swarm.flash[rows], swarm.eeprom[rows], tick)
            return
        for cohort in self._cohorts:
            cohort.alive &= ~np.isin(cohort.members, rows)
        self._cohorts = [c for c in self._cohorts if c.alive.any()]
        bundles = [self._flash_bundle(int(i)) for i in rows]
        names = np.array([b.name if b is not None else "" for b in bundles])
        for bundle in {b.name: b for b in bundles if b is not None}.values():
            members = rows[names == bundle.name]  # an unknown image runs nothing
            period = self.world.rules.period_ticks
            robots = Robots(
                uid=swarm.uid[members][None].astype(np.int32),
                calibration=swarm.motor_values[members][None].copy(),
                rngs=(np.random.default_rng([self.seed, 2, tick, int(members[0])]),),
                tx_phase=((self.world.phase[0, members] - tick) % period)[None],
                tx_period=period,
            )
            self._cohorts.append(Cohort(bundle, members, tick, bundle.make_controller(), robots))


class _KilolibDrive(Controller):
    """The world's controller: hands every tick to the live world's kilolib rules."""

    name = "kilolib"

    def __init__(self, live: LiveWorld) -> None:
        self._live = live

    def reset(self, robots: Robots) -> None:
        """Nothing to reset: programs are reset as they start (see ``LiveWorld``)."""

    def step(self, tick: int, sensing: Sensing) -> Action:
        """One tick of every robot."""
        return self._live._decide(tick, sensing)


def _with_ohc_messages(
    sensing: Sensing, messages: list[tuple[np.ndarray, np.ndarray, int]]
) -> Sensing:
    """The sensing with the OHC's user messages appended to the robots' inboxes."""
    if not messages:
        return sensing
    runs, n, slots, width = sensing.inbox_data.shape
    extra = len(messages)

    def widened(array: np.ndarray | None, fill: int) -> np.ndarray | None:
        if array is None:
            return None
        out = np.full((*array.shape[:2], slots + extra, *array.shape[3:]), fill, array.dtype)
        out[:, :, :slots] = array
        return out

    count = sensing.inbox_count.copy()
    data, types = widened(sensing.inbox_data, 0), widened(sensing.inbox_type, 0)
    distance = widened(sensing.inbox_distance, MIN_DISTANCE_MM)
    low = widened(sensing.inbox_low_gain, OHC_READING)
    high = widened(sensing.inbox_high_gain, OHC_READING)
    for robots, payload, msg_type in messages:
        rows = np.flatnonzero(robots)
        slot = np.minimum(count[0, rows], slots + extra - 1)
        data[0, rows, slot] = payload
        types[0, rows, slot] = msg_type
        count[0, rows] += 1
    return Sensing(
        light=sensing.light,
        inbox_count=count,
        inbox_data=data,
        inbox_type=types,
        inbox_distance=distance,
        inbox_low_gain=low,
        inbox_high_gain=high,
    )


def _physical(config: WorldConfig, robots: int, truths: PhysicalTruths | None) -> WorldConfig:
    """The world's configuration: ``robots`` robots; with truths, ideal sensing for their layer."""
    update: dict = {"robots": robots}
    if truths is not None:
        comms = config.comms.model_copy(
            update={
                "radius_mm": truths.range_mm,
                "msg_success": 1.0,
                "distance_noise_mm": 0.0,
                "distance_coefficient": 1.0,
            }
        )
        light = config.light.model_copy(update={"noise_sd": 0.0})
        update |= {"comms": comms, "light": light}
    return config.model_copy(update=update)


def _install_calibration(swarm: Swarm, calibration: np.ndarray) -> None:
    """Write the world's factory calibration (robots, 4) to EEPROM and the values in effect."""
    for column, address in enumerate(ee.MOTOR_ADDRESSES.values()):
        swarm.eeprom[:, address] = calibration[:, column]
    swarm.motor_values[:] = calibration

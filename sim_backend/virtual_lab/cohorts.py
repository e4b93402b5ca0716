"""Programs running on virtual robots: one controller per cohort of robots that started together.

A cohort is the robots that ran setup() of one program at one tick (a RUN broadcast starts
most of the swarm at once). Its controller was reset then, for those robots only, and is
stepped on the ticks when any member is RUNNING; a member that left RUNNING (paused) keeps
its program state, so a later RUN resumes loop() without setup(), as kilolib does. A member
that starts again (RESET, an upload, or power-on) leaves for a new cohort. The controller's
tick counts from the cohort's start, as the simulator's does from a run's start.

A compiled controller (one with ``fused_runner``) is stepped for the RUNNING members alone.
A Python controller is stepped for its whole cohort, and what the members not RUNNING
decide is discarded (their program state runs on while they are paused), EEPROM writes and
debug lines included. After a step ``eeprom`` holds the RUNNING members' EEPROM writes (swarm
rows, addresses, values) and ``lines`` their debug lines (swarm rows, texts).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np

from ohc_protocol.messages import DATA_BYTES
from sim_backend.controllers.interface import Controller, Robots, Sensing
from sim_backend.programs import ProgramBundle
from sim_backend.programs.led_states import state_levels
from sim_backend.world.jit import call_with_kernel


@numba.njit(cache=True, error_model="numpy")
def _step_members(kernel, tick, active, light, count, data, types, dist, cstate, params, uid, cal, motors, message, message_type, transmit, state):  # fmt: skip
    """One tick of a compiled controller for the active robots of a cohort (run 0)."""
    for i in range(active.size):
        if active[i]:
            tx, s, mt = kernel(
                tick, 0, i, light, count, data, types, dist, cstate, params, uid, cal, motors,
                message,
            )  # fmt: skip
            transmit[0, i] = tx
            state[0, i] = s
            message_type[0, i] = mt


@dataclass
class Cohort:
    """Robots (``members``, indices into the swarm) running one program since ``start_tick``."""

    bundle: ProgramBundle
    members: np.ndarray
    start_tick: int
    controller: Controller
    robots: Robots
    alive: np.ndarray = field(init=False)  # members that have not started anew since
    motors: np.ndarray = field(init=False)
    message: np.ndarray = field(init=False)
    message_type: np.ndarray = field(init=False)
    transmit: np.ndarray = field(init=False)
    state: np.ndarray = field(init=False)
    eeprom: tuple[np.ndarray, np.ndarray, np.ndarray] | None = field(init=False, default=None)
    lines: tuple[np.ndarray, tuple[str, ...]] | None = field(init=False, default=None)
    led_levels: np.ndarray | None = field(init=False, default=None)  # by state code (led_states)

    def __post_init__(self) -> None:
        k = self.members.size
        self.alive = np.ones(k, bool)
        self.motors = np.zeros((1, k, 2), np.uint8)
        self.message = np.zeros((1, k, DATA_BYTES), np.uint8)
        self.message_type = np.zeros((1, k), np.uint8)
        self.transmit = np.zeros((1, k), np.bool_)
        self.state = np.zeros((1, k), np.int8)
        if self.bundle.led_states:  # a stand-in shows its state's colour, as its C program does
            names = tuple(getattr(self.controller, "state_names", ()))
            self.led_levels = state_levels(self.bundle.led_states, names)
        self.controller.reset(self.robots)

    def leds(self, active: np.ndarray) -> np.ndarray | None:
        """The r, g, b levels the ``active`` members show for their state (None: unknown)."""
        if self.led_levels is None:
            return None
        return self.led_levels[self.state[0, active]]

    def step(self, tick: int, running: np.ndarray, sensing: Sensing) -> np.ndarray:
        """One tick for the members RUNNING in ``running`` (robots,); returns that member mask."""
        active = self.alive & running[self.members]
        self.eeprom = self.lines = None
        if not active.any():
            return active
        sub = _subset(sensing, self.members)
        local = tick - self.start_tick
        runner = self.controller.fused_runner()
        if runner is not None:
            kernel, cstate, params = runner
            call_with_kernel(
                _step_members, kernel, local, active, sub.light, sub.inbox_count, sub.inbox_data, sub.inbox_type,
                sub.inbox_distance, cstate, params, self.robots.uid, self.robots.calibration,
                self.motors, self.message, self.message_type, self.transmit, self.state,
            )  # fmt: skip
            return active
        action = self.controller.step(local, sub)
        for name in ("motors", "message", "message_type", "transmit", "state"):
            getattr(self, name)[0, active] = np.asarray(getattr(action, name))[0, active]
        self._take_side_effects(active)
        return active

    def _take_side_effects(self, active: np.ndarray) -> None:
        """The EEPROM writes and debug lines of the active members, by swarm row."""
        writes = self.controller.eeprom_writes()
        if writes is not None and len(writes):
            keep = (writes.run == 0) & active[writes.robot]
            if keep.any():
                self.eeprom = (
                    self.members[writes.robot[keep]],
                    writes.address[keep],
                    writes.value[keep],
                )
        printed = self.controller.debug_lines()
        if printed is not None and len(printed):
            keep = (printed.run == 0) & active[printed.robot]
            if keep.any():
                texts = tuple(t for t, k in zip(printed.text, keep, strict=True) if k)
                self.lines = (self.members[printed.robot[keep]], texts)

    def success(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Declared success (members,) and its world tick (-1 if none), if the program declares it."""
        declared = self.controller.success()
        if declared is None:
            return None
        done, tick = (np.asarray(a)[0] for a in declared)
        return done.astype(bool), np.where(tick >= 0, tick + self.start_tick, -1)


def _subset(sensing: Sensing, members: np.ndarray) -> Sensing:
    """The sensing of ``members`` only, as a one-run (1, k, ...) view."""
    return Sensing(
        light=np.ascontiguousarray(sensing.light[:, members]),
        inbox_count=np.ascontiguousarray(sensing.inbox_count[:, members]),
        inbox_data=np.ascontiguousarray(sensing.inbox_data[:, members]),
        inbox_type=np.ascontiguousarray(sensing.inbox_type[:, members]),
        inbox_distance=np.ascontiguousarray(sensing.inbox_distance[:, members]),
        inbox_low_gain=_members(sensing.inbox_low_gain, members),
        inbox_high_gain=_members(sensing.inbox_high_gain, members),
    )


def _members(array: np.ndarray | None, members: np.ndarray) -> np.ndarray | None:
    return None if array is None else np.ascontiguousarray(array[:, members])

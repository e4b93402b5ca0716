"""The station's survey program as a simulator controller (the C program's stand-in).

Every robot broadcasts its uid and a counter of its messages sent so far (``SURVEY_TYPE``)
and moves in place: it pivots about its left leg with its turn-left value for a few
seconds, pauses, and pivots again, so its distance to every neighbour keeps changing by up
to a body's width while it never wanders out of range. A robot told to listen (an addressed
``SURVEY_CONTROL_TYPE``) stands still, stops broadcasting and prints what it hears on its
debug serial port, in the lines ``ohc_protocol.survey_program`` reads. A message counts as
sent when the world's transmit slot for the robot came while it offered one (kilolib's
message_tx_success), from the transmit phase the world gives the program.
"""

from __future__ import annotations

import numpy as np

from ohc_protocol.calibration_program import EVERY_ROBOT
from ohc_protocol.kilolib import TICKS_PER_SECOND
from ohc_protocol.messages import DATA_BYTES
from ohc_protocol.survey_program import (
    MODE_LISTEN,
    SURVEY_CONTROL_TYPE,
    SURVEY_TYPE,
    ModeChange,
    SurveyReading,
    mode_line,
    survey_line,
)
from sim_backend.controllers.interface import (
    Action,
    Controller,
    DebugLines,
    Robots,
    Sensing,
)

HEARD_SLOTS = 8  # messages a listener prints per loop (the C program's buffer)
PIVOT_TICKS = (TICKS_PER_SECOND, 4 * TICKS_PER_SECOND)  # how long a sender pivots (1..4 s)
PAUSE_TICKS = (15, 62)  # and pauses (0.5..2 s)


class SurveyProgram(Controller):
    """Broadcasting, moving in place, and a listener printing what it hears."""

    name = "survey"
    state_names = ("broadcasting", "listening")

    def reset(self, robots: Robots) -> None:
        """Every robot broadcasting, still; its first pivot a little later."""
        self.robots = robots
        shape = robots.shape
        self.uid = robots.uid.astype(np.int64)
        self.turn_left = robots.calibration[..., 0].astype(np.uint8)
        self.listening = np.zeros(shape, bool)
        self.counter = np.zeros(shape, np.int64)
        self.offered = np.zeros(shape, bool)
        phase = robots.tx_phase
        self.tx_phase = np.zeros(shape, np.int64) if phase is None else np.asarray(phase, np.int64)
        self.tx_period = int(robots.tx_period)
        self.pivoting = np.zeros(shape, bool)
        self.until = np.stack([rng.integers(*PAUSE_TICKS, shape[1]) for rng in robots.rngs])
        self._lines: DebugLines | None = None

    def step(self, tick: int, sensing: Sensing) -> Action:
        """Modes, the counter, what listeners print, and the motion in place."""
        lines: list[tuple[int, int, str]] = []
        self._modes(tick, sensing, lines)
        sent = self.offered & ((tick - self.tx_phase) % self.tx_period == 0)
        self.counter[sent] = (self.counter[sent] + 1) & 0xFFFF
        self._listen(tick, sensing, lines)
        self._move(tick)
        shape = self.uid.shape
        message = np.zeros((*shape, DATA_BYTES), np.uint8)
        message[..., 0], message[..., 1] = self.uid & 0xFF, self.uid >> 8
        message[..., 2], message[..., 3] = self.counter & 0xFF, self.counter >> 8
        self.offered = ~self.listening
        motors = np.zeros((*shape, 2), np.uint8)
        motors[..., 0] = np.where(self.pivoting & ~self.listening, self.turn_left, 0)
        self._lines = (
            DebugLines(
                np.array([r for r, _, _ in lines], np.int64),
                np.array([i for _, i, _ in lines], np.int64),
                tuple(t for _, _, t in lines),
            )
            if lines
            else None
        )
        return Action(
            motors=motors,
            message=message,
            message_type=np.full(shape, SURVEY_TYPE, np.uint8),
            transmit=self.offered.copy(),
            state=self.listening.astype(np.int8),
        )

    def debug_lines(self) -> DebugLines | None:
        """What the robots printed in the last step."""
        return self._lines

    # ----- the parts of a step -------------------------------------------------------------
    def _modes(self, tick: int, sensing: Sensing, lines: list) -> None:
        """Control messages addressed to a robot (or to all) set its mode; a change is printed."""
        data, types, filled = _inbox(sensing)
        control = filled & (types == SURVEY_CONTROL_TYPE)
        uid = data[..., 0].astype(np.int64) | (data[..., 1].astype(np.int64) << 8)
        mine = control & ((uid == self.uid[..., None]) | (uid == EVERY_ROBOT))
        has = mine.any(axis=-1)
        last = mine.shape[-1] - 1 - np.argmax(mine[..., ::-1], axis=-1)  # the latest wins
        wanted = np.take_along_axis(data[..., 2], last[..., None], axis=-1)[..., 0] == MODE_LISTEN
        change = has & (wanted != self.listening)
        self.listening[change] = wanted[change]
        for r, i in zip(*np.nonzero(change), strict=True):
            lines.append((r, i, mode_line(ModeChange(bool(self.listening[r, i]), tick))))

    def _listen(self, tick: int, sensing: Sensing, lines: list) -> None:
        """Listeners print every survey message they heard this tick (up to HEARD_SLOTS)."""
        if not self.listening.any():
            return
        data, types, filled = _inbox(sensing)
        heard = filled & (types == SURVEY_TYPE) & self.listening[..., None]
        low = sensing.inbox_low_gain
        high = sensing.inbox_high_gain
        for r, i in zip(*np.nonzero(heard.any(axis=-1)), strict=True):
            slots = np.flatnonzero(heard[r, i])
            for k in slots[:HEARD_SLOTS]:
                d = data[r, i, k]
                reading = SurveyReading(
                    uid=int(d[0]) | int(d[1]) << 8,
                    counter=int(d[2]) | int(d[3]) << 8,
                    low_gain=-1 if low is None else int(low[r, i, k]),
                    high_gain=-1 if high is None else int(high[r, i, k]),
                    tick=tick,
                )
                lines.append((r, i, survey_line(reading)))
            if slots.size > HEARD_SLOTS:
                lines.append((r, i, f"survey-dropped {slots.size - HEARD_SLOTS}"))

    def _move(self, tick: int) -> None:
        """Senders pivot, pause, pivot again, for random spells."""
        due = tick >= self.until
        if not due.any():
            return
        self.pivoting[due] = ~self.pivoting[due]
        for r, rng in enumerate(self.robots.rngs):
            rows = np.flatnonzero(due[r])
            if rows.size:
                pivot = rng.integers(*PIVOT_TICKS, rows.size)
                pause = rng.integers(*PAUSE_TICKS, rows.size)
                self.until[r, rows] = tick + np.where(self.pivoting[r, rows], pivot, pause)


def _inbox(sensing: Sensing):
    """The inbox's data (runs, robots, K, 9), types (runs, robots, K) and filled slots."""
    slots = sensing.inbox_type.shape[-1]
    filled = np.arange(slots) < sensing.inbox_count[..., None]
    return sensing.inbox_data, sensing.inbox_type, filled


def survey_program() -> SurveyProgram:
    """The registry's factory for the survey program."""
    return SurveyProgram()

"""The station's survey program: its messages and the lines a listening robot prints.

firmware/survey.c: every robot broadcasts its uid and a counter of its messages sent so far
(type ``SURVEY_TYPE``), and moves a little in place. A robot switched to listener mode (an
addressed ``SURVEY_CONTROL_TYPE`` message) stands still, stops broadcasting and prints on
its debug serial port, for every survey message it hears, one line

    survey <uid> <counter> <low_gain> <high_gain> <tick>

(the sender, its counter, the two raw distance readings and the listener's kilo_ticks when
it heard it), ``survey-dropped <n>`` when it had to drop messages, and on every change of
mode ``survey-mode <0|1> <tick>`` (1: listening). The counter says which of a sender's
messages were missed; the mode lines pin the listener's ticks to the station's clock.
firmware/include/station_messages.h holds the same numbers for the C side.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ohc_protocol.calib import UID_MAX
from ohc_protocol.calibration_program import EVERY_ROBOT
from ohc_protocol.errors import PacketError
from ohc_protocol.messages import DATA_BYTES, Message

SURVEY_TYPE = 0x41
SURVEY_CONTROL_TYPE = 0x42
MODE_BROADCAST = 0
MODE_LISTEN = 1
_LINE = re.compile(r"^survey (\d+) (\d+) (-?\d+) (-?\d+) (\d+)$")
_DROPPED = re.compile(r"^survey-dropped (\d+)$")
_MODE = re.compile(r"^survey-mode ([01]) (\d+)$")


@dataclass(frozen=True)
class SurveyMode:
    """Switch robot ``uid`` (or ``EVERY_ROBOT``) to listening or to broadcasting."""

    uid: int
    listen: bool

    def __post_init__(self) -> None:
        if not isinstance(self.uid, int) or not 0 <= self.uid <= UID_MAX:
            raise PacketError(f"a robot uid is 0..{UID_MAX}, got {self.uid!r}")

    def to_message(self) -> Message:
        """The control message the OHC forwards."""
        mode = MODE_LISTEN if self.listen else MODE_BROADCAST
        data = bytes([self.uid & 0xFF, self.uid >> 8, mode]).ljust(DATA_BYTES, b"\0")
        return Message(data, SURVEY_CONTROL_TYPE)


def every_robot_mode(listen: bool) -> SurveyMode:
    """Switch every robot in range."""
    return SurveyMode(EVERY_ROBOT, listen)


@dataclass(frozen=True)
class SurveyReading:
    """One message a listener heard: the sender's uid and counter, the raw low/high-gain
    readings, and the listener's kilo_ticks when it heard it."""

    uid: int
    counter: int
    low_gain: int
    high_gain: int
    tick: int


@dataclass(frozen=True)
class ModeChange:
    """The listener entered listening (``listen``) or broadcasting at its kilo_ticks ``tick``."""

    listen: bool
    tick: int


def parse_survey_line(line: str) -> SurveyReading | ModeChange | int | None:
    """A listener's printed line: a reading, a change of mode, the number of readings it
    dropped, or None for anything else."""
    text = line.strip()
    match = _LINE.match(text)
    if match:
        uid, counter, low, high, tick = (int(g) for g in match.groups())
        return SurveyReading(uid, counter, low, high, tick)
    mode = _MODE.match(text)
    if mode:
        return ModeChange(mode.group(1) == "1", int(mode.group(2)))
    dropped = _DROPPED.match(text)
    return int(dropped.group(1)) if dropped else None


def survey_line(reading: SurveyReading) -> str:
    """The line a listener prints for ``reading``."""
    r = reading
    return f"survey {r.uid} {r.counter} {r.low_gain} {r.high_gain} {r.tick}"


def mode_line(change: ModeChange) -> str:
    """The line a listener prints on a change of mode."""
    return f"survey-mode {int(change.listen)} {change.tick}"


def survey_sender(message: Message) -> tuple[int, int]:
    """(uid, counter) of a survey robot's broadcast."""
    if message.type != SURVEY_TYPE:
        raise PacketError(f"not a survey message: type 0x{message.type:02X}")
    d = message.data
    return d[0] | d[1] << 8, d[2] | d[3] << 8

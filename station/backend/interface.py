"""The controller interface: one API over a simulated swarm, a virtual lab and a real one.

Everything a trial, a calibration procedure or the panel does to a swarm goes through a
``Backend``, so the same code runs on any of them. In the spirit of python-can's ``BusABC``
the base class owns what every backend shares: validation of what is sent, lab-second units
on one clock, the safe stop, an idempotent ``close()``, the context manager and a warning
when a backend is never closed. A backend implements only the few ``_``-methods at the end.

Three backends implement it: ``sim`` (the Kilobot world), ``virtual`` (the real backend
driving a virtual lab: its pty and camera), ``real`` (an OHC on a serial port and an overhead
camera); ``station.backend.names`` registers them by name and ``station.backend.opening`` is
the one way to open them.

What a backend offers, every time in lab seconds of ``backend.clock``:
- ``upload(program)``: program the swarm; an ``UploadResult``;
- robot commands broadcast for a duration, then the broadcast stopped: ``run``, ``pause``
  (kilogui's Pause: WAKEUP, robots go IDLE), ``sleep``, ``wakeup``, ``reset``, ``voltage``,
  ``charge``, and ``bootload`` (BOOT, before an upload); ``stop_broadcast()``;
- ``calibrate(payload)`` (the CALIB modes and SAVE), ``read_uid(bit)`` (READUID) and
  ``send_message(type, data)``;
- ``toggle_led()``: the OHC's own LED (a link check a person can see; ``port`` is None for a
  backend without an OHC, which refuses it);
- ``observe(duration_s, every_s=...)``: timestamped pose batches (uid, x_mm, y_mm,
  theta_rad, seen / predicted / lost) in arena millimetres; a simulator's batches are
  ``Observation``s that also carry what it knows per robot (light, LED, program state);
- ``camera_view()``: the camera's latest frame with the poses tracked in it (None: no
  camera), for a person watching; it consumes nothing ``observe`` yields;
- ``safe_stop(reason)``: pause, then stop the broadcast, and say so. Leaving the context
  manager by an error or Ctrl-C calls it.

A backend may be watched (``camera_view``, ``observe``) from one thread while another drives
it; the commands themselves come from one thread at a time. ``on_send(text)``, when set, is
told of every command as it goes out, whoever sends it (a trial, the safe stop, a panel).
"""

from __future__ import annotations

import difflib
import sys
import warnings
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from ohc_protocol.calib import CalibPayload, readuid_message
from ohc_protocol.clock import WALL_CLOCK, LabClock
from ohc_protocol.errors import OHCError
from ohc_protocol.messages import Message, MessageType, user_message
from ohc_protocol.program import Program
from vision_tracker.arena import ArenaCalibration
from vision_tracker.tracker import STATE_NAMES, PoseBatch

__all__ = [
    "COMMANDS",
    "Backend",
    "BackendError",
    "CameraView",
    "Observation",
    "PoseBatch",
    "STATE_NAMES",
    "UploadResult",
    "describe_error",
    "did_you_mean",
]

# Robot commands a user can broadcast, by the names the CLI and the panel use.
COMMANDS: dict[str, MessageType] = {
    "run": MessageType.RUN,
    "pause": MessageType.WAKEUP,  # kilogui's Pause button: robots go IDLE
    "wakeup": MessageType.WAKEUP,
    "sleep": MessageType.SLEEP,
    "reset": MessageType.RESET,
    "voltage": MessageType.VOLTAGE,
    "charge": MessageType.CHARGE,
}

# How long a command is broadcast by default (lab s): long enough for every robot in range,
# short enough not to flood the channel; sleeping robots need over 8 s to hear WAKEUP.
DEFAULT_COMMAND_S = 1.0
SAFE_STOP_PAUSE_S = 2.0


class BackendError(Exception):
    """A backend could not be opened, or failed while driving the swarm (a user error: the CLI
    prints it as one line). The interface imports no other station module, so this root is
    its own."""


def describe_error(error: BaseException) -> str:
    """An error as its type and message ("TimeoutError" alone when it has no message): why
    a safe stop failed, always said."""
    text = str(error)
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


@dataclass(frozen=True)
class UploadResult:
    """What an upload did: pages, complete passes, lab seconds taken, why it ended,
    (simulator) which controller the robots now run, and per robot whether it is programmed.

    ``programmed``: uid -> True (left the bootloader for the new program), False (still in
    it, or never entered it), None (not verifiable: not tracked, too few frames, no camera);
    ``why``: uid -> what the camera saw that decided it;
    ``verified``: whether the camera (or the simulator) checked the robots at all;
    ``measured_ir_loss``: the IR part loss the robots' page flashes showed in the first pass
    (None: not measured), from ``loss_pages`` robot-pages; ``max_passes``: the bound used.
    """

    program: str
    page_count: int
    passes_completed: int
    elapsed_s: float
    ended_by: str  # "passes", "time", "cancel", "programmed" or "selected" (sim)
    controller: str | None = None
    programmed: dict[int, bool | None] = field(default_factory=dict)
    verified: bool = False
    why: dict[int, str] = field(default_factory=dict)
    measured_ir_loss: float | None = None
    loss_pages: int = 0
    max_passes: int | None = None

    @property
    def unprogrammed(self) -> tuple[int, ...]:
        """The robots seen not programmed (False), in uid order."""
        return tuple(sorted(u for u, ok in self.programmed.items() if ok is False))


@dataclass(frozen=True)
class Observation(PoseBatch):
    """A pose batch with what a simulated swarm also knows per robot (None: not known).

    ``light``: the last get_ambientlight() reading (int16, -1 before the first);
    ``led``: the colour shown, kilolib's RGB code r | g << 2 | b << 4 (each 0..3);
    ``led_confidence``: how sure the camera's reading of ``led`` is (0..1, NaN: not read;
    None: known without a camera, as the simulator knows it);
    ``led_levels``: the camera's reading before rounding (robots, 3: r, g, b, each 0..3 real,
    NaN: not read; None: no camera), where a flash shorter than the exposure shows faintly;
    ``program_state``: the program's own state code, named by ``program_states``;
    ``camera_program_state``: the program's state as the camera read it from each robot's LED
    through the program's ``led_states`` (int8, -1: no state), also named by ``program_states``;
    ``success_t_s``: when the program declared success (lab s of the clock; NaN: not yet);
    ``tracked``: whether the poses came through the camera and the tracker.
    """

    light: np.ndarray | None = None
    led: np.ndarray | None = None
    led_confidence: np.ndarray | None = None
    led_levels: np.ndarray | None = None
    program_state: np.ndarray | None = None
    camera_program_state: np.ndarray | None = None
    program_states: tuple[str, ...] = ()
    success_t_s: np.ndarray | None = None
    tracked: bool = False


@dataclass(frozen=True)
class CameraView:
    """The camera's latest frame and what was tracked in it: what a person watching sees.

    ``image``: (height, width) uint8 grey; ``t_s``: its lab time; ``poses``: the robots
    tracked in it (arena mm; an ``Observation`` where the backend knows more);
    ``calibration``: maps arena millimetres to the image's pixels (``to_pixels``).
    """

    image: np.ndarray
    t_s: float
    poses: PoseBatch
    calibration: ArenaCalibration


class Backend(ABC):
    """A swarm behind one interface; subclasses implement the ``_``-methods only."""

    name: ClassVar[str] = "backend"
    port: str | None = None  # the OHC's serial port; None: no OHC (a simulator)

    def __init__(
        self, *, clock: LabClock = WALL_CLOCK, notify: Callable[[str], None] | None = None
    ) -> None:
        self.clock = clock
        self._notify = notify or _to_stderr
        self._closed = False
        self._stopped = True  # no safe stop needed: nothing sent since the last one (or ever)
        self.on_send: Callable[[str], None] | None = None

    # ----- commands ----------------------------------------------------------------------
    def upload(
        self,
        program: Program,
        *,
        passes: int | None = None,
        duration_s: float | None = None,
        max_passes: int | None = None,
        progress: Callable[[int], None] | None = None,
        cancel: Callable[[], bool] | None = None,
    ) -> UploadResult:
        """Program every robot in range with ``program``; ``progress(n)`` as packets go out;
        ``cancel()`` true ends it between packets (``ended_by`` "cancel"). Without
        ``passes`` or ``duration_s`` a backend with a camera passes until every tracked robot
        has left its bootloader, at most ``max_passes`` times (default: what the part loss
        needs, ``passes_needed``); ``programmed`` in the result says which robots did."""
        self._check_open()
        for name, count in (("passes", passes), ("max passes", max_passes)):
            if count is not None and count < 1:
                raise BackendError(f"upload {name} must be at least 1, got {count}")
        _check_seconds("upload duration", duration_s, allow_none=True)
        self._stopped = False
        limit = f"{passes} passes" if passes else "the default passes"
        if duration_s is not None:
            limit = f"at most {duration_s:g} s" if passes is None else f"{limit}, {duration_s:g} s"
        self._check_program(program)
        self._sent(
            f"upload {program.name}: {program.page_count} pages (sha256 {program.sha256[:12]}), "
            f"{limit}"
        )
        return self._upload(
            program,
            passes=passes,
            duration_s=duration_s,
            max_passes=max_passes,
            progress=progress,
            cancel=cancel,
        )

    def upload_steps(
        self, program: Program, *, passes: int | None = None, duration_s: float | None = None
    ) -> int | None:
        """The steps ``upload`` reports to ``progress`` when it runs to its end (0: it sends
        nothing, as a simulator; None: not known ahead, as with a time limit)."""
        return self._upload_steps(program, passes, duration_s)

    def command(
        self, name: str, duration_s: float = DEFAULT_COMMAND_S, *, keep: bool = False
    ) -> None:
        """Broadcast the robot command ``name`` (see COMMANDS) for ``duration_s``, then stop
        the broadcast (unless ``keep``: it then runs until the next command or stop)."""
        self._check_open()
        if name not in COMMANDS:
            raise BackendError(f"unknown robot command {name!r}{did_you_mean(name, COMMANDS)}")
        _check_seconds(f"{name} duration", duration_s)
        message = Message.command(COMMANDS[name])
        self._stopped = False
        self._sent_broadcast(f"{COMMANDS[name].name} ({name})", duration_s, keep)
        self._broadcast(message, duration_s, keep)

    def run(self, duration_s: float = DEFAULT_COMMAND_S) -> None:
        """Start (or resume) the program on every robot: RUN, then stop the broadcast."""
        self.command("run", duration_s)

    def pause(self, duration_s: float = DEFAULT_COMMAND_S) -> None:
        """Pause every robot (kilogui's Pause: WAKEUP; robots go IDLE, motors off)."""
        self.command("pause", duration_s)

    def wakeup(self, duration_s: float = DEFAULT_COMMAND_S) -> None:
        """Wake sleeping robots (they listen every 8 s: give more than 8 s) into IDLE."""
        self.command("wakeup", duration_s)

    def sleep(self, duration_s: float = DEFAULT_COMMAND_S) -> None:
        """Put every robot to sleep (low power; wakes to listen every 8 s)."""
        self.command("sleep", duration_s)

    def reset(self, duration_s: float = DEFAULT_COMMAND_S) -> None:
        """Restart the program on every robot (setup() runs again on the next RUN)."""
        self.command("reset", duration_s)

    def voltage(self, duration_s: float = DEFAULT_COMMAND_S) -> None:
        """Robots show their battery level on the LED."""
        self.command("voltage", duration_s)

    def charge(self, duration_s: float = DEFAULT_COMMAND_S) -> None:
        """Robots enter charging mode."""
        self.command("charge", duration_s)

    def bootload(self, duration_s: float = DEFAULT_COMMAND_S, *, keep: bool = False) -> None:
        """Broadcast BOOT (kilogui's Bootload): robots enter their bootloader, ready for pages.
        Not a trial's command: ``upload`` sends its own BOOT first."""
        self._check_open()
        _check_seconds("bootload duration", duration_s)
        self._stopped = False
        self._sent_broadcast("BOOT (bootload)", duration_s, keep)
        self._broadcast(Message.command(MessageType.BOOT), duration_s, keep)

    def toggle_led(self) -> None:
        """Toggle the OHC's own LED: a check of the link a person can see."""
        self._check_open()
        if self.port is None:
            raise BackendError(f"the {self.name} backend has no overhead controller (no OHC LED)")
        self._sent("LEDTOGGLE (the OHC's own LED)")
        self._toggle_led()

    def stop_broadcast(self) -> None:
        """End any repeating broadcast (the OHC's STOP)."""
        self._check_open()
        self._sent("STOP")
        self._stop_broadcast()

    def calibrate(
        self, payload: CalibPayload, duration_s: float = DEFAULT_COMMAND_S, *, keep: bool = False
    ) -> None:
        """Broadcast a CALIB message (a test mode moves every robot in range; SAVE stores)."""
        self._check_open()
        _check_seconds("calibration duration", duration_s)
        self._stopped = False
        message = payload.to_message()
        self._sent_broadcast(
            f"CALIB {payload.mode.name} data {message.data.hex(' ')}", duration_s, keep
        )
        self._broadcast(message, duration_s, keep)

    def read_uid(
        self, bit: int, duration_s: float = DEFAULT_COMMAND_S, *, keep: bool = False
    ) -> None:
        """Broadcast READUID for uid ``bit`` (0..15): robots with the bit set turn left (and
        keep turning after the broadcast), the others stand still."""
        self._check_open()
        _check_seconds("read-uid duration", duration_s)
        try:
            message = readuid_message(bit)
        except OHCError as error:
            raise BackendError(str(error)) from None
        self._stopped = False
        self._sent_broadcast(f"READUID bit {bit}", duration_s, keep)
        self._broadcast(message, duration_s, keep)

    def send_message(
        self,
        msg_type: int,
        data: bytes,
        duration_s: float = DEFAULT_COMMAND_S,
        *,
        single: bool = False,
        keep: bool = False,
    ) -> None:
        """Send a user message (type 0..127, up to 9 data bytes): repeated for
        ``duration_s``, or once (``single``)."""
        self._check_open()
        message = user_message(bytes(data), msg_type)
        self._stopped = False
        what = f"message type {msg_type} data {message.data.hex(' ')}"
        if single:
            self._sent(f"{what}, once")
            self._send_once(message)
            return
        _check_seconds("message duration", duration_s)
        self._sent_broadcast(what, duration_s, keep)
        self._broadcast(message, duration_s, keep)

    # ----- observing ---------------------------------------------------------------------
    def observe(
        self, duration_s: float | None = None, *, every_s: float | None = None
    ) -> Iterator[PoseBatch]:
        """Pose batches from now on, for ``duration_s`` lab seconds (None: until the caller
        stops iterating), at most one per ``every_s`` lab seconds (None: every one the
        backend makes: each camera frame, or the simulator's camera rate). Times are lab
        seconds of ``clock``."""
        self._check_open()
        _check_seconds("observation duration", duration_s, allow_none=True)
        _check_seconds("observation interval", every_s, allow_none=True)
        if every_s == 0:
            every_s = None
        return self._observe(duration_s, every_s)

    def camera_view(self) -> CameraView | None:
        """The camera's latest frame with the poses tracked in it; None before the first
        frame or for a backend without a camera."""
        self._check_open()
        return self._camera_view()

    @property
    def uids(self) -> tuple[int, ...]:
        """The robots this backend knows by uid (the roster, or the simulated swarm)."""
        return self._uids()

    def notify(self, text: str) -> None:
        """Tell the user something about the swarm (stderr by default; the ``notify`` option)."""
        self._notify(text)

    # ----- the safe stop and the life cycle ------------------------------------------------
    def safe_stop(self, reason: str = "stopping") -> None:
        """Pause every robot, then stop the broadcast, and say so on the notifier."""
        if self._closed:
            return
        self._stopped = True  # tried once: leaving the context does not try again
        self._sent_broadcast(f"safe stop ({reason}): WAKEUP", SAFE_STOP_PAUSE_S, False)
        self._broadcast(Message.command(MessageType.WAKEUP), SAFE_STOP_PAUSE_S, False)
        self._stop_broadcast()
        self._notify(f"safe stop ({reason}): paused every robot and stopped the broadcast")

    def close(self) -> None:
        """Release the backend (port, camera, threads). Idempotent."""
        if self._closed:
            return
        try:
            self._close()
        finally:
            self._closed = True

    @property
    def closed(self) -> bool:
        """Whether ``close`` was called."""
        return self._closed

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if exc_type is not None and not self._closed and not self._stopped:
                reason = "interrupted" if issubclass(exc_type, KeyboardInterrupt) else "error"
                try:
                    self.safe_stop(f"{reason}: {exc}" if str(exc) else reason)
                except (OHCError, BackendError, OSError) as error:  # said, not raised
                    self._notify(f"safe stop failed: {describe_error(error)}")
        finally:
            self.close()

    def __del__(self) -> None:
        if not getattr(self, "_closed", True):
            warnings.warn(f"{type(self).__name__} was never closed", ResourceWarning, stacklevel=2)

    def _check_open(self) -> None:
        if self._closed:
            raise BackendError(f"the {self.name} backend is closed")

    def _sent(self, text: str) -> None:
        """Tell ``on_send`` what is going out."""
        if self.on_send is not None:
            self.on_send(text)

    def _sent_broadcast(self, what: str, duration_s: float, keep: bool) -> None:
        """Tell ``on_send`` of a broadcast and how it ends."""
        if keep:
            ends = (
                "repeating until STOP"
                if duration_s == 0
                else f"for {duration_s:g} s, left repeating"
            )
        else:
            ends = f"for {duration_s:g} s, then STOP"
        self._sent(f"{what} {ends}")

    # ----- what a backend implements ---------------------------------------------------------
    @abstractmethod
    def _upload(
        self,
        program: Program,
        *,
        passes: int | None,
        duration_s: float | None,
        max_passes: int | None,
        progress: Callable[[int], None] | None,
        cancel: Callable[[], bool] | None,
    ) -> UploadResult:
        """Put ``program`` on the robots."""

    @abstractmethod
    def _broadcast(self, message: Message, duration_s: float, keep: bool) -> None:
        """Repeat ``message`` to every robot for ``duration_s`` lab s, then stop unless ``keep``."""

    @abstractmethod
    def _send_once(self, message: Message) -> None:
        """Send ``message`` a single time."""

    @abstractmethod
    def _stop_broadcast(self) -> None:
        """End any repeating broadcast."""

    @abstractmethod
    def _observe(self, duration_s: float | None, every_s: float | None) -> Iterator[PoseBatch]:
        """Yield pose batches for ``duration_s`` lab seconds (None: forever), at most one per
        ``every_s`` lab seconds (None: as they come)."""

    @abstractmethod
    def _uids(self) -> tuple[int, ...]:
        """The uids of the robots."""

    def _upload_steps(
        self, program: Program, passes: int | None, duration_s: float | None
    ) -> int | None:
        """The steps an upload reports; None: not known."""
        return None

    def _check_program(self, program: Program) -> None:  # noqa: B027 (an optional hook)
        """Refuse a program this backend's robots must not get, before anything is sent."""

    def _toggle_led(self) -> None:
        """Toggle the OHC's LED (a backend with a ``port`` implements it)."""
        raise BackendError(f"the {self.name} backend cannot toggle its OHC's LED")

    def _camera_view(self) -> CameraView | None:
        """The latest frame and its poses; None: no camera."""
        return None

    def _close(self) -> None:  # noqa: B027 (an optional hook, not abstract)
        """Release resources; called once."""


def did_you_mean(name: str, choices) -> str:
    """ ", did you mean 'x'?" for the closest choice, or the list of choices."""
    close = difflib.get_close_matches(name, list(choices), n=1)
    if close:
        return f"; did you mean {close[0]!r}?"
    return f"; choose from {', '.join(sorted(choices))}"


def _check_seconds(what: str, value: float | None, *, allow_none: bool = False) -> None:
    """Refuse a duration that is not a finite number of seconds >= 0."""
    if value is None and allow_none:
        return
    if not isinstance(value, int | float) or not (0 <= value < float("inf")):
        raise BackendError(f"{what} must be a finite number of seconds >= 0, got {value!r}")


def _to_stderr(text: str) -> None:
    print(f"kilostation: {text}", file=sys.stderr)

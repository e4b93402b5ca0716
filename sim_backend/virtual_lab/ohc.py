"""The virtual OHC: a pseudo-terminal that speaks the OHC's serial protocol to virtual robots.

Open it, hand ``lab.port`` to any serial program (pyserial, kilogui, a terminal), and watch
the robots react. A service thread reads the pty, runs the firmware model and the robots, and
stops when the lab is closed. Every time is lab time, from the OHC's ``LabClock``: bytes are
stamped on arrival in lab seconds, and the OHC's timings (page bursts, repeats, wake-ups) run
``clock.scale`` times faster than the wall clock. ``attach(world)`` joins a physical world
(``live.LiveWorld``): the IR messages go to its ``receive`` and the thread advances it.
"""

from __future__ import annotations

import select
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np

from ohc_protocol.clock import LabClock
from sim_backend.errors import LabFailedError

from .config import VirtualLabConfig
from .firmware import OHCFirmware
from .pty import PtyPair
from .robot import VirtualRobot
from .states import BOOTLOADER, STATE_NAMES
from .swarm import Swarm

IDLE_POLL_S = 0.02  # wall seconds between service-loop turns when nothing is due
OHC_BAUD = 38400


class Physics(Protocol):
    """A world the robots live in: it hears the OHC's IR messages and follows the lab clock."""

    def receive(self, message: bytes, mask: np.ndarray, t_s: float) -> None: ...

    def advance_to(self, t_s: float) -> int: ...


class VirtualOHC:
    """A virtual overhead controller serving a pty, with a swarm of virtual robots.

    Robots start as a freshly powered-on kilolib swarm: every program's ``kilo_init`` leaves
    the robot IDLE (blinking green), so all robots are IDLE, with factory calibration in
    EEPROM and, unless ``initial_image`` is given, an erased program area. Options (see
    ``VirtualLabConfig``): ``robots``, ``ir_loss`` (chance per robot and message), ``seed``,
    ``wake_interval_s`` (8.0), ``page_busy_s`` (0.117), ``ir_repeat_s`` (0.01), ``uids``,
    all times in lab seconds of ``clock`` (default: a real-time clock started now).
    """

    def __init__(
        self,
        robots: int = 30,
        ir_loss: float = 0.0,
        seed: int | None = 0,
        *,
        wake_interval_s: float = 8.0,
        page_busy_s: float = 0.117,
        ir_repeat_s: float = 0.01,
        uids: Sequence[int] | None = None,
        initial_image: bytes | None = None,
        clock: LabClock | None = None,
    ) -> None:
        self.config = VirtualLabConfig(
            robots=robots,
            ir_loss=ir_loss,
            seed=seed,
            wake_interval_s=wake_interval_s,
            page_busy_s=page_busy_s,
            ir_repeat_s=ir_repeat_s,
            uids=None if uids is None else tuple(uids),
        )
        self.clock = clock if clock is not None else LabClock(1.0)
        rng = np.random.default_rng(self.config.seed)
        self._lock = threading.RLock()
        self._swarm = Swarm(
            np.array(self.config.uid_list()), rng, self.config.wake_interval_s, initial_image
        )
        self._firmware = OHCFirmware(
            self._swarm, rng, self.config.ir_loss, self.config.page_busy_s, self.config.ir_repeat_s
        )
        self.robots = [VirtualRobot(self._swarm, i, self._lock) for i in range(self._swarm.n)]
        self._world: Physics | None = None
        self._error: BaseException | None = None
        self._bytes_garbled = 0
        self._wrong_baud: int | None = None
        self._stop = threading.Event()
        self._pty = PtyPair()
        self.port: str = self._pty.path
        self._closed = False
        self._thread = threading.Thread(target=self._serve, name="virtual-ohc", daemon=True)
        self._thread.start()

    # ----- lifecycle ---------------------------------------------------------------------
    def __enter__(self) -> VirtualOHC:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop serving and close the pty (the port vanishes for whoever has it open)."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=5.0)
        self._pty.close()

    @property
    def swarm(self) -> Swarm:
        """The robots' arrays (robots, ...), for vectorised readers; hold ``lock`` while reading."""
        return self._swarm

    @property
    def lock(self) -> threading.RLock:
        """The lock the service thread holds while it changes the swarm."""
        return self._lock

    def attach(self, world: Physics) -> None:
        """Join ``world`` to the robots: it receives the IR messages and follows the clock."""
        with self._lock:
            world.advance_to(self.clock.now())
            self._firmware.deliver = world.receive
            self._world = world

    @property
    def closed(self) -> bool:
        """Whether ``close`` was called."""
        return self._closed

    # ----- the service thread ------------------------------------------------------------
    def _serve(self) -> None:
        try:
            clock = self.clock
            while not self._stop.is_set():
                with self._lock:
                    now = clock.now()
                    self._firmware.advance(now)
                    if self._world is not None:
                        self._world.advance_to(now)
                    wait = clock.wall_seconds(self._firmware.next_event() - clock.now())
                ready, _, _ = select.select(
                    [self._pty.master], [], [], min(max(wait, 0.0), IDLE_POLL_S)
                )
                if ready:
                    arrived = clock.now()  # before waiting for the lock: the arrival time
                    with self._lock:  # read and act as one step for observers
                        data = self._pty.read()
                        self._firmware.advance(arrived)
                        self._take(data, arrived)
        except BaseException as error:  # kept for the user's thread to raise
            if not self._stop.is_set():
                self._error = error

    def _take(self, data: bytes, t: float) -> None:
        """Hand bytes to the firmware, unless the port is set to a baud rate the OHC cannot read.

        A UART at the wrong rate sees framing errors and wrong bytes; they are counted, not fed.
        """
        baud = self._pty.baud()
        if baud == OHC_BAUD:
            self._firmware.feed(data, t)
        else:
            self._bytes_garbled += len(data)
            self._wrong_baud = baud

    def _check(self) -> None:
        if self._error is not None:
            raise LabFailedError(
                f"virtual OHC on {self.port} stopped: {self._error!r}"
            ) from self._error

    # ----- inspection --------------------------------------------------------------------
    def robot(self, uid: int) -> VirtualRobot:
        """The robot with this uid (KeyError naming the uid if there is none)."""
        for robot in self.robots:
            if robot.uid == uid:
                return robot
        raise KeyError(f"no virtual robot has uid {uid}")

    def wait_until(self, predicate: Callable[[VirtualOHC], bool], timeout_s: float) -> bool:
        """Poll ``predicate(lab)`` (under the lab's lock: a consistent snapshot) until true or
        ``timeout_s`` wall seconds have passed."""
        deadline = time.monotonic() + timeout_s
        while True:
            self._check()
            with self._lock:
                if predicate(self):
                    return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.01)

    def states(self) -> list[str]:
        """Every robot's state name, in ``robots`` order."""
        with self._lock:
            return [STATE_NAMES[int(code)] for code in self._swarm.state]

    def status(self) -> dict[str, Any]:
        """Robots by state, upload progress and the OHC's counters, as plain data."""
        self._check()
        with self._lock:
            swarm, firmware = self._swarm, self._firmware
            codes, counts = np.unique(swarm.state, return_counts=True)
            booting = swarm.state == BOOTLOADER
            involved = booting | swarm.boot_completed
            return {
                "port": self.port,
                "robots": swarm.n,
                "states": {STATE_NAMES[int(c)]: int(k) for c, k in zip(codes, counts, strict=True)},
                "upload": {
                    "page_total": firmware.page_total,
                    "pages_sent": len(firmware.pages_sent),
                    "in_bootloader": int(booting.sum()),
                    "completed": int(swarm.boot_completed.sum()),
                    "pages_written": int(swarm.boot.written[involved].sum()),
                    "pages_needed": int(swarm.boot.page_total[involved].astype(np.int64).sum()),
                },
                "ohc": {
                    "broadcast": firmware.broadcast,
                    "led": firmware.led_on,
                    "packets": dict(firmware.packets),
                    "unknown_packets": firmware.unknown_packets,
                    "packets_overwritten": firmware.packets_overwritten,
                    "bytes_received": firmware.bytes_received,
                    "bytes_lost": firmware.bytes_lost,
                    "bytes_garbled": self._bytes_garbled,
                    "wrong_baud": self._wrong_baud,
                    "ir_messages": firmware.ir_messages,
                },
            }

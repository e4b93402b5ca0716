"""One virtual robot: a read-only view of its row in the swarm's arrays."""

from __future__ import annotations

import threading

from . import eeprom as ee
from .states import MOTION_NAMES, STATE_NAMES
from .swarm import Swarm


class VirtualRobot:
    """Inspect one robot of a running virtual lab; every read is a consistent snapshot."""

    def __init__(self, swarm: Swarm, index: int, lock: threading.RLock) -> None:
        self._swarm = swarm
        self._index = index
        self._lock = lock

    def __repr__(self) -> str:
        return f"VirtualRobot(uid={self.uid}, state={self.state!r})"

    @property
    def index(self) -> int:
        """Position of the robot in ``lab.robots``."""
        return self._index

    @property
    def uid(self) -> int:
        """The uid the program runs with (from EEPROM at start, changed by CALIB UID)."""
        with self._lock:
            return int(self._swarm.uid[self._index])

    @property
    def state(self) -> str:
        """kilolib's state name, or "BOOTLOADER"."""
        with self._lock:
            return STATE_NAMES[int(self._swarm.state[self._index])]

    @property
    def flash(self) -> bytes:
        """The program area of flash, 0x7000 bytes (erased bytes read 0xFF)."""
        with self._lock:
            return self._swarm.flash[self._index].tobytes()

    @property
    def program_pages(self) -> int:
        """Pages of the installed program (the page total of the last completed upload)."""
        with self._lock:
            return int(self._swarm.program_pages[self._index])

    @property
    def program_hash(self) -> str:
        """SHA-256 (hex) of the installed program's pages."""
        with self._lock:
            return self._swarm.program_hash(self._index)

    @property
    def pages_written(self) -> set[int]:
        """Pages written in the current (or last) bootloader session."""
        with self._lock:
            return {int(p) for p in self._swarm.boot.written[self._index].nonzero()[0]}

    @property
    def page_total(self) -> int:
        """The page total the bootloader works towards (220 until a BOOTPGM_SIZE arrives)."""
        with self._lock:
            return int(self._swarm.boot.page_total[self._index])

    @property
    def calibration(self) -> dict[str, int]:
        """Values in effect: uid and the four motor values (0..255)."""
        with self._lock:
            values = self._swarm.motor_values[self._index]
            names = list(ee.MOTOR_ADDRESSES)
            return {"uid": self.uid} | {name: int(v) for name, v in zip(names, values, strict=True)}

    @property
    def saved_calibration(self) -> dict[str, int]:
        """The uid and motor values stored in EEPROM (what the next program start loads)."""
        with self._lock:
            image = self._swarm.eeprom[self._index : self._index + 1]
            saved = {"uid": int(ee.read_uid(image)[0])}
            return saved | {name: int(image[0, a]) for name, a in ee.MOTOR_ADDRESSES.items()}

    @property
    def eeprom(self) -> bytes:
        """The robot's whole EEPROM, 1024 bytes (see ``eeprom.py`` for the map)."""
        with self._lock:
            return self._swarm.eeprom[self._index].tobytes()

    @property
    def led(self) -> tuple[int, int, int]:
        """The colour shown, (r, g, b) each 0..3 as kilolib's RGB()."""
        with self._lock:
            r, g, b = self._swarm.leds()[self._index]
            return int(r), int(g), int(b)

    @property
    def motion(self) -> str:
        """Motion in MOVING: "STOP", "LEFT", "RIGHT" or "STRAIGHT"."""
        with self._lock:
            return MOTION_NAMES[int(self._swarm.motion[self._index])]

    @property
    def motors(self) -> tuple[int, int]:
        """Motor duties (left, right), 0..255, as the robot sets them in MOVING."""
        with self._lock:
            left, right = self._swarm.motors()[self._index]
            return int(left), int(right)

    @property
    def setup_runs(self) -> int:
        """How often setup() ran since the program last started."""
        with self._lock:
            return int(self._swarm.setup_runs[self._index])

    @property
    def voltage(self) -> int:
        """Battery reading in ADC counts (about 547 at 3.2 V, 716 at 4.2 V)."""
        with self._lock:
            return int(self._swarm.voltage[self._index])

    @property
    def last_message(self) -> tuple[int, bytes] | None:
        """The last user message (type < 0x80, GPS included) as (type, 9 data bytes)."""
        with self._lock:
            if self._swarm.messages_received[self._index] == 0:
                return None
            raw = self._swarm.last_message[self._index].tobytes()
            return raw[9], raw[:9]

    @property
    def messages_received(self) -> int:
        """User messages received since the lab opened."""
        with self._lock:
            return int(self._swarm.messages_received[self._index])

    @property
    def last_gps(self) -> dict[str, int] | None:
        """The last GPS entry addressed to this uid: id, x, y (i16), theta (i8)."""
        with self._lock:
            if self._swarm.gps_received[self._index] == 0:
                return None
            raw = self._swarm.last_gps[self._index].tobytes()
        return {
            "id": int.from_bytes(raw[0:2], "little"),
            "x": int.from_bytes(raw[2:4], "little", signed=True),
            "y": int.from_bytes(raw[4:6], "little", signed=True),
            "theta": int.from_bytes(raw[6:7], "little", signed=True),
        }

"""The robots of the virtual lab as arrays (robots, ...), following kilolib's state machine.

What a robot does with an IR message follows kilolib: user messages (types below 0x80, GPS
included) go to the program and are kept for inspection; BOOT enters the bootloader; RESET
restarts the program (IDLE, setup() to run again, calibration reloaded from EEPROM); SLEEP,
WAKEUP, CHARGE, VOLTAGE set SLEEPING, IDLE, CHARGING, BATTERY; RUN enters SETUP unless in
SETUP or RUNNING (so pause then RUN resumes loop() without setup()); CALIB and READUID enter
MOVING. Every system message except RUN, READUID and CALIB switches the motors off.

Choices where the spec is silent:
- A robot stays in SETUP until the next model step (at most a few ms), then RUNNING.
- A sleeping robot wakes exactly ``wake_interval_s`` after falling asleep, listens 10 ms, and
  110 ms if the IR channel is busy then (kilolib waits 100 ms more when it hears a carrier);
  messages in that window are received; still SLEEPING after it, it sleeps again.
- CALIB SAVE writes EEPROM when the robot is in MOVING, as kilolib checks; any CALIB mode
  other than SAVE enters MOVING, the UID mode too (with the motors stopped).
- Robots sit off the charger, so CHARGING shows the LED off; battery levels are fixed.
"""

from __future__ import annotations

import hashlib

import numpy as np

from . import bootloader as bl
from . import eeprom as ee
from . import messages as m
from . import states as s

LISTEN_S = 0.010
LISTEN_CARRIER_S = 0.110

# LED colours as kilolib's RGB(r, g, b), each 0..3.
LED_OFF = (0, 0, 0)
LED_GREEN = (0, 3, 0)
LED_BLUE = (0, 0, 3)
LED_DIM_BLUE = (0, 0, 1)


class Swarm:
    """The state of every virtual robot; methods take masks and apply kilolib's rules."""

    def __init__(
        self,
        uids: np.ndarray,
        rng: np.random.Generator,
        wake_interval_s: float,
        initial_image: bytes | None = None,
    ) -> None:
        n = len(uids)
        self.n = n
        self.wake_interval_s = wake_interval_s
        self.eeprom = ee.factory_eeproms(np.asarray(uids), rng)
        self.flash = np.full((n, bl.PROGRAM_BYTES), 0xFF, dtype=np.uint8)
        self.program_pages = np.zeros(n, dtype=np.int16)
        if initial_image:
            self.flash[:, : len(initial_image)] = np.frombuffer(initial_image, dtype=np.uint8)
            self.program_pages[:] = -(-len(initial_image) // bl.PAGE_BYTES)
        self.voltage = rng.integers(600, 717, size=n).astype(np.int16)
        self.boot = bl.BootloaderState(n)
        self.boot_completed = np.zeros(n, dtype=bool)
        self.state = np.full(n, s.IDLE, dtype=np.int8)
        self.has_setup = np.zeros(n, dtype=bool)
        self.setup_runs = np.zeros(n, dtype=np.int32)
        self.setups = np.zeros(n, dtype=np.int64)  # setup() runs since power-on, never reset
        self.uid = np.zeros(n, dtype=np.uint16)
        self.motor_values = np.zeros((n, 4), dtype=np.uint8)  # turn L, turn R, straight L, R
        self.motion = np.zeros(n, dtype=np.int8)
        self.motors_on = np.zeros(n, dtype=bool)
        self.led = np.zeros((n, 3), dtype=np.uint8)
        self.next_wake = np.full(n, np.inf)
        self.window_start = np.full(n, np.inf)
        self.window_end = np.full(n, -np.inf)
        self.last_message = np.zeros((n, 10), dtype=np.uint8)
        self.messages_received = np.zeros(n, dtype=np.int64)
        self.last_gps = np.zeros((n, 9), dtype=np.uint8)
        self.gps_received = np.zeros(n, dtype=np.int64)
        self.start_program(np.ones(n, dtype=bool))

    # ----- program start and the sleep cycle -------------------------------------------
    def start_program(self, mask: np.ndarray) -> None:
        """Start the program in flash (power-on, RESET, bootloader exit): kilo_init's IDLE."""
        self.state[mask] = s.IDLE
        self.has_setup[mask] = False
        self.setup_runs[mask] = 0
        self.uid[mask] = ee.read_uid(self.eeprom[mask])
        addresses = list(ee.MOTOR_ADDRESSES.values())
        self.motor_values[mask] = self.eeprom[mask][:, addresses]
        self.motion[mask] = s.MOVE_STOP
        self.motors_on[mask] = False
        self.led[mask] = LED_OFF
        self._leave_sleep(mask)

    def _leave_sleep(self, mask: np.ndarray) -> None:
        self.next_wake[mask] = np.inf
        self.window_start[mask] = np.inf
        self.window_end[mask] = -np.inf

    def update_sleep(self, t: float, carrier: bool) -> None:
        """Open and close the listening windows of sleeping robots up to time ``t`` (s)."""
        sleeping = self.state == s.SLEEPING
        closed = sleeping & (self.window_end <= t) & np.isfinite(self.window_start)
        self.next_wake[closed] = self.window_end[closed] + self.wake_interval_s
        self.window_start[closed] = np.inf
        self.window_end[closed] = -np.inf
        due = sleeping & (self.next_wake <= t) & ~np.isfinite(self.window_start)
        self.window_start[due] = self.next_wake[due]
        self.window_end[due] = self.next_wake[due] + (LISTEN_CARRIER_S if carrier else LISTEN_S)

    def listening(self, t: float) -> np.ndarray:
        """Robots that can hear IR at time ``t``: all but those asleep outside a window."""
        asleep = (self.state == s.SLEEPING) & ~((self.window_start <= t) & (t < self.window_end))
        return ~asleep

    def step(self, t: float, carrier: bool) -> None:
        """Advance what happens between messages: SETUP runs setup() once, then RUNNING."""
        self.finish_setup()
        self.update_sleep(t, carrier)

    def finish_setup(self) -> None:
        """Robots in SETUP run setup() (unless it ran since the program started) and go RUNNING."""
        setting_up = self.state == s.SETUP
        if not setting_up.any():
            return
        first = setting_up & ~self.has_setup
        self.setup_runs[first] += 1
        self.setups[first] += 1
        self.has_setup[setting_up] = True
        self.state[setting_up] = s.RUNNING

    # ----- receiving a message -----------------------------------------------------------
    def receive(self, message: bytes, mask: np.ndarray, t: float) -> None:
        """Robots in ``mask`` received the 12-byte IR ``message`` at time ``t`` (s)."""
        if not mask.any() or not m.crc_ok(message):
            return
        data, msg_type = message[:9], message[9]
        in_boot = mask & (self.state == s.BOOTLOADER)
        self._bootloader_message(data, msg_type, in_boot)
        self._program_message(data, msg_type, mask & ~in_boot, t)

    def _bootloader_message(self, data: bytes, msg_type: int, mask: np.ndarray) -> None:
        if not mask.any():
            return
        if msg_type == m.MSG_BOOTPGM_PAGE:
            wrote, done = bl.receive_page_part(self.boot, self.flash, mask, data)
            self.led[mask & ~wrote] = LED_DIM_BLUE
            self.led[wrote] = LED_GREEN
            self._finish_upload(done)
        elif msg_type == m.MSG_BOOTPGM_SIZE:
            self._finish_upload(bl.receive_page_total(self.boot, mask, data[0]))
        elif msg_type == m.MSG_BOOT:
            self.boot.restart(mask)
            self.led[mask] = LED_BLUE
        else:
            self.start_program(bl.leaves_on_stray_message(self.boot, mask))

    def _finish_upload(self, done: np.ndarray) -> None:
        if done.any():
            self.program_pages[done] = self.boot.page_total[done]
            self.boot_completed[done] = True
            self.start_program(done)

    def _program_message(self, data: bytes, msg_type: int, mask: np.ndarray, t: float) -> None:
        if not mask.any():
            return
        if msg_type < m.MSG_BOOT:
            self._user_message(data, msg_type, mask)
            return
        if msg_type not in (m.MSG_READUID, m.MSG_RUN, m.MSG_CALIB):
            self.motors_on[mask] = False
        if msg_type == m.MSG_BOOT:
            self.state[mask] = s.BOOTLOADER
            self.boot.restart(mask)
            self.boot_completed[mask] = False
            self.led[mask] = LED_BLUE
            self._leave_sleep(mask)
        elif msg_type == m.MSG_RESET:
            self.start_program(mask)
        elif msg_type == m.MSG_SLEEP:
            falling = mask & (self.state != s.SLEEPING)
            self.state[mask] = s.SLEEPING
            self._leave_sleep(falling)
            self.next_wake[falling] = t + self.wake_interval_s
        elif msg_type in (m.MSG_WAKEUP, m.MSG_CHARGE, m.MSG_VOLTAGE):
            new = {m.MSG_WAKEUP: s.IDLE, m.MSG_CHARGE: s.CHARGING, m.MSG_VOLTAGE: s.BATTERY}
            self.state[mask] = new[msg_type]
            self._leave_sleep(mask)
        elif msg_type == m.MSG_RUN:
            start = mask & (self.state != s.SETUP) & (self.state != s.RUNNING)
            self.motors_on[start] = True
            self.state[start] = s.SETUP
            self._leave_sleep(start)
        elif msg_type == m.MSG_CALIB:
            self._calib_message(data, mask)
        elif msg_type == m.MSG_READUID:
            # Robots turn while bit data[0] of their uid is set: the host reads uids bit by bit.
            self._enter_moving(mask)
            bit = data[0]
            has_bit = (self.uid.astype(np.int64) >> bit) & 1 == 1 if bit < 16 else False
            self.motion[mask] = s.MOVE_STOP
            self.motion[mask & has_bit] = s.MOVE_LEFT

    def _user_message(self, data: bytes, msg_type: int, mask: np.ndarray) -> None:
        self.last_message[mask] = np.frombuffer(bytes(data) + bytes([msg_type]), dtype=np.uint8)
        self.messages_received[mask] += 1
        if msg_type == m.MSG_GPS:
            mine = mask & (self.uid == (data[0] | (data[1] << 8)))
            self.last_gps[mine] = np.frombuffer(bytes(data), dtype=np.uint8)
            self.gps_received[mine] += 1

    def _enter_moving(self, mask: np.ndarray) -> None:
        entering = mask & (self.state != s.MOVING)
        self.motors_on[entering] = True
        self.led[entering] = LED_OFF
        self.motion[entering] = s.MOVE_STOP
        self.state[entering] = s.MOVING
        self._leave_sleep(entering)

    def _calib_message(self, data: bytes, mask: np.ndarray) -> None:
        mode = data[0]
        if mode == m.CALIB_SAVE:
            saving = mask & (self.state == s.MOVING)
            rows = np.flatnonzero(saving)
            self.eeprom[rows, ee.UID] = self.uid[rows] & 0xFF
            self.eeprom[rows, ee.UID + 1] = self.uid[rows] >> 8
            for column, address in enumerate(ee.MOTOR_ADDRESSES.values()):
                self.eeprom[rows, address] = self.motor_values[rows, column]
            self.motors_on[saving] = False
            self.state[saving] = s.IDLE
            return
        if mode == m.CALIB_UID:
            self.uid[mask] = data[1] | (data[2] << 8)
            self.motion[mask] = s.MOVE_STOP
        elif mode == m.CALIB_TURN_LEFT:
            self.motor_values[mask, 0] = data[3]
            self.motion[mask] = s.MOVE_LEFT
        elif mode == m.CALIB_TURN_RIGHT:
            self.motor_values[mask, 1] = data[4]
            self.motion[mask] = s.MOVE_RIGHT
        elif mode == m.CALIB_STRAIGHT:
            self.motor_values[mask, 2] = data[5]
            self.motor_values[mask, 3] = data[6]
            self.motion[mask] = s.MOVE_STRAIGHT
        self._enter_moving_keep_motion(mask)

    def _enter_moving_keep_motion(self, mask: np.ndarray) -> None:
        entering = mask & (self.state != s.MOVING)
        self.motors_on[entering] = True
        self.state[entering] = s.MOVING
        self._leave_sleep(entering)

    # ----- what an observer sees ---------------------------------------------------------
    def motors(self) -> np.ndarray:
        """Motor duties (robots, 2) as set_motors(left, right) in MOVING; 0 elsewhere."""
        duties = np.zeros((self.n, 2), dtype=np.uint8)
        moving = (self.state == s.MOVING) & self.motors_on
        if not moving.any():
            return duties
        values = self.motor_values
        left = moving & (self.motion == s.MOVE_LEFT)
        right = moving & (self.motion == s.MOVE_RIGHT)
        straight = moving & (self.motion == s.MOVE_STRAIGHT)
        duties[left, 0] = values[left, 0]
        duties[right, 1] = values[right, 1]
        duties[straight] = values[straight][:, 2:4]
        return duties

    def leds(self) -> np.ndarray:
        """The colour (robots, 3) each robot shows, RGB 0..3 as kilolib's set_color."""
        colours = self.led.copy()
        colours[self.state == s.SLEEPING] = LED_OFF
        colours[self.state == s.IDLE] = LED_GREEN
        colours[self.state == s.CHARGING] = LED_OFF
        battery = self.state == s.BATTERY
        v = self.voltage[:, None]
        battery_colour = np.where(
            v > 682,
            LED_GREEN,
            np.where(v > 648, LED_BLUE, np.where(v > 614, (3, 3, 0), (3, 0, 0))),
        )
        colours[battery] = battery_colour[battery]
        return colours

    def program_hash(self, index: int) -> str:
        """SHA-256 (hex) of robot ``index``'s program pages, as the upload announced them."""
        size = int(self.program_pages[index]) * bl.PAGE_BYTES
        return hashlib.sha256(self.flash[index, :size].tobytes()).hexdigest()

    def program_hashes(self, index: int) -> list[str]:
        """The hashes robot ``index``'s program may be known by, how the lab recognises it:
        that of every page the upload announced, then one per trailing page all 0x00 or all
        0xFF left off (kilogui announces size / 128 + 1 pages, so an image of whole pages
        gets a zero page more; on a robot it is never run)."""
        pages = int(self.program_pages[index])
        flash = self.flash[index]
        hashes = [self.program_hash(index)]
        while pages > 1:
            last = flash[(pages - 1) * bl.PAGE_BYTES : pages * bl.PAGE_BYTES]
            if not (np.all(last == 0x00) or np.all(last == 0xFF)):
                break
            pages -= 1
            hashes.append(hashlib.sha256(flash[: pages * bl.PAGE_BYTES].tobytes()).hexdigest())
        return hashes

"""Emulated Kilobot boards, one ATmega328P per robot, stepped together in lock-step quanta.

Each board runs the exact bytes in its flash from 0x0000 (after ``load``) on simavr's core at
8 MHz. The station reads what the board drives (motors: Timer2's OCR2A / OCR2B while DDRB3 /
DDRD3 enable the drivers; the LED: six DDR bits) and feeds what its sensors see (ADC 7 the
ambient light, 6 the battery), both in ADC counts. See ``board.c`` for the pin facts.

Why the quantum is safe: in this slice robots interact only through the world (motion,
light), which moves once per world tick (1/31 s, 258 064 cycles); a quantum of
``QUANTUM_CYCLES`` (1024 cycles, 128 us) is far below that, so every board has run exactly
to the tick's end before the world reads its outputs, whatever the quantum. The quantum
bounds what a board-to-board signal (the IR pulses of the next slice) could lag: 1024
cycles is under four of kilolib's 269-cycle bit times, and a lag that is the same for every
pulse of a message leaves the intervals kilolib's receiver decodes unchanged.
"""

from __future__ import annotations

import numpy as np

from ohc_protocol import kilolib
from sim_backend.errors import VirtualLabError

from .binding import load

FREQUENCY_HZ = 8_000_000
FLASH_BYTES = 32 * 1024
QUANTUM_CYCLES = 1024
STATES = ("limbo", "stopped", "running", "sleeping", "step", "step_done", "done", "crashed")


class Boards:
    """``n`` emulated boards (all erased, stopped until loaded); ``close()`` frees them."""

    def __init__(self, n: int) -> None:
        module = load()
        self._ffi, self._lib = module.ffi, module.lib
        self.n = int(n)
        self._boards = self._ffi.new("kb_board *[]", self.n)
        for i in range(self.n):
            board = self._lib.kb_new()
            if board == self._ffi.NULL:
                self.close()
                raise MemoryError("simavr could not make an atmega328p")
            self._boards[i] = board
        self.loaded = np.zeros(self.n, dtype=bool)
        self.executed_cycles = 0

    def close(self) -> None:
        """Free every board. Idempotent."""
        boards, self._boards = self._boards, None
        if boards is None:
            return
        for i in range(self.n):
            if boards[i] != self._ffi.NULL:
                self._lib.kb_free(boards[i])

    @property
    def _open(self):
        """The boards' array; closed boards are an error (freed memory is never touched)."""
        if self._boards is None:
            raise VirtualLabError("the emulated boards were closed")
        return self._boards

    def _array(self, kind: str, array: np.ndarray):
        return self._ffi.from_buffer(kind, array)

    def load(self, rows: np.ndarray, flash: np.ndarray, eeprom: np.ndarray, cycle: int) -> None:
        """Write ``flash`` (rows, bytes) and ``eeprom`` (rows, 1024) into the boards ``rows`` and
        reset them to 0x0000, their clocks at ``cycle``. Flash past the bytes given is erased."""
        rows = np.asarray(rows, dtype=np.int64)
        for k, row in enumerate(rows):
            code = np.ascontiguousarray(flash[k], dtype=np.uint8)
            data = np.ascontiguousarray(eeprom[k], dtype=np.uint8)
            board = self._open[int(row)]
            self._lib.kb_load(
                board,
                self._array("uint8_t[]", code),
                code.size,
                self._array("uint8_t[]", data),
                data.size,
            )
            self._lib.kb_set_cycle(board, int(cycle))
        self.loaded[rows] = True

    def set_inputs(self, light: np.ndarray, battery: np.ndarray) -> None:
        """The ADC levels every board's converter reads now: light (ch 7), battery (ch 6)."""
        light = np.ascontiguousarray(np.clip(light, 0, 1023), dtype=np.int16)
        battery = np.ascontiguousarray(np.clip(battery, 0, 1023), dtype=np.int16)
        self._lib.kb_set_inputs(
            self._open, self.n, self._array("int16_t[]", light), self._array("int16_t[]", battery)
        )

    def run(self, active: np.ndarray, target_cycle: int) -> int:
        """Run the ``active`` loaded boards to ``target_cycle`` in lock-step quanta (the others'
        clocks move there, nothing run); the cycles they executed (sleep jumped over counts)."""
        mask = np.ascontiguousarray(np.asarray(active, dtype=bool) & self.loaded, dtype=np.uint8)
        done = int(
            self._lib.kb_run(
                self._open,
                self.n,
                self._array("uint8_t[]", mask),
                int(target_cycle),
                QUANTUM_CYCLES,
            )
        )
        self.executed_cycles += done
        return done

    def run_alone(self, row: int, cycles: int) -> int:
        """Board ``row`` run ``cycles`` more by simavr's own loop (no quanta, no board I/O):
        the floor the benchmark compares with."""
        return int(self._lib.kb_run_alone(self._open[row], int(cycles)))

    def outputs(self) -> tuple[np.ndarray, np.ndarray]:
        """What the boards drive: motor duties (n, 2: ccw, cw) and LED levels (n, 3: r, g, b)."""
        motors = np.zeros((self.n, 2), dtype=np.uint8)
        led = np.zeros((self.n, 3), dtype=np.uint8)
        self._lib.kb_outputs(
            self._open, self.n, self._array("uint8_t[]", motors), self._array("uint8_t[]", led)
        )
        return motors, led

    def cycle(self, row: int) -> int:
        """Board ``row``'s clock (cycles since power-on)."""
        return int(self._lib.kb_cycle(self._open[row]))

    def state(self, row: int) -> str:
        """Board ``row``'s core state (running, sleeping, done, crashed, ...)."""
        code = int(self._lib.kb_state(self._open[row]))
        return STATES[code] if 0 <= code < len(STATES) else str(code)

    def pc(self, row: int) -> int:
        """Board ``row``'s program counter (a byte address)."""
        return int(self._lib.kb_pc(self._open[row]))

    def register(self, row: int, address: int) -> int:
        """One byte of board ``row``'s data space (an I/O register or SRAM)."""
        return int(self._lib.kb_read_data(self._open[row], int(address)))

    def flash(self, row: int, size: int = FLASH_BYTES) -> bytes:
        """The first ``size`` bytes of board ``row``'s flash."""
        out = np.zeros(size, dtype=np.uint8)
        self._lib.kb_read_flash(self._open[row], self._array("uint8_t[]", out), size)
        return out.tobytes()

    def eeprom(self, row: int) -> np.ndarray:
        """Board ``row``'s EEPROM (1024 bytes)."""
        out = np.zeros(kilolib.EEPROM_SIZE, dtype=np.uint8)
        self._lib.kb_read_eeprom(self._open[row], self._array("uint8_t[]", out), out.size)
        return out

    def eeproms_into(self, rows: np.ndarray, out: np.ndarray) -> None:
        """Copy the EEPROMs of the boards selected by ``rows`` (n,) bool into those rows of
        ``out`` (n, 1024) uint8, in place."""
        selected = np.ascontiguousarray(rows, dtype=np.uint8)
        if not selected.any():
            return
        if out.dtype != np.uint8 or out.shape != (self.n, kilolib.EEPROM_SIZE):
            raise ValueError(f"eeproms_into: out must be uint8 ({self.n}, {kilolib.EEPROM_SIZE})")
        if not out.flags.c_contiguous:
            raise ValueError("eeproms_into: out must be C-contiguous")
        self._lib.kb_read_eeproms(
            self._open,
            self.n,
            self._array("uint8_t[]", selected),
            self._array("uint8_t[]", out),
            kilolib.EEPROM_SIZE,
        )

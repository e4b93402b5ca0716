"""kilolib's bootloader, for a whole swarm at once: pages arrive in 22 IR parts.

Rules modelled from the bootloader's behaviour (kilolib bootldr.c):
- A BOOTPGM_PAGE message carries page number, word offset and three 16-bit words; they go
  into a page buffer of 64 + 2 words and a byte counter grows by 6.
- The counter restarts whenever a part of a *different* page arrives, so a page missing a part
  is not kept across passes: on the next pass it needs all 22 parts again. (The buffer is not
  cleared. With a one-page program and no other page in between, the counter carries over to
  the next pass and the page is written with a stale part, as on the robot.)
- At 128 bytes or more the page is written to flash unless it already was (a bitmap of
  written pages), and the written-page count grows; when it equals the page total the new
  program starts. BOOTPGM_SIZE sets the total (220 until then) and starts the program too if
  the count already equals it. BOOT restarts the bootloader from scratch.
- Any other message returns to the old program, but only while no page has been written.
Out-of-range parts that would overrun the robot's buffer (word offset > 63) or write the
bootloader itself (page >= 224) are ignored here; on a robot they would corrupt memory.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ohc_protocol.packets import PAGE_SIZE
from ohc_protocol.program import BOOTLOADER_ADDRESS

PAGE_BYTES = PAGE_SIZE
PAGE_WORDS = PAGE_BYTES // 2
BUFFER_WORDS = PAGE_WORDS + 2
PROGRAM_BYTES = BOOTLOADER_ADDRESS  # flash below the bootloader
MAX_PAGES = PROGRAM_BYTES // PAGE_BYTES  # 224 pages below the bootloader
DEFAULT_PAGE_TOTAL = 220
PARTS_PER_PAGE = 22
BYTES_PER_PART = 6


@dataclass
class BootloaderState:
    """The bootloader's RAM on every robot, arrays shaped (robots, ...)."""

    robots: int
    page_total: np.ndarray = field(init=False)
    page_count: np.ndarray = field(init=False)
    page_address: np.ndarray = field(init=False)
    byte_count: np.ndarray = field(init=False)
    buffer: np.ndarray = field(init=False)
    written: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        n = self.robots
        self.page_total = np.full(n, DEFAULT_PAGE_TOTAL, dtype=np.uint8)
        self.page_count = np.zeros(n, dtype=np.uint8)
        self.page_address = np.zeros(n, dtype=np.uint8)
        self.byte_count = np.zeros(n, dtype=np.uint16)
        self.buffer = np.zeros((n, BUFFER_WORDS), dtype=np.uint16)
        self.written = np.zeros((n, MAX_PAGES), dtype=bool)

    def restart(self, mask: np.ndarray) -> None:
        """Enter the bootloader afresh on the masked robots (its RAM starts zeroed)."""
        self.page_total[mask] = DEFAULT_PAGE_TOTAL
        self.page_count[mask] = 0
        self.page_address[mask] = 0
        self.byte_count[mask] = 0
        self.buffer[mask] = 0
        self.written[mask] = False


def receive_page_part(
    boot: BootloaderState, flash: np.ndarray, mask: np.ndarray, data: bytes
) -> tuple[np.ndarray, np.ndarray]:
    """Apply one BOOTPGM_PAGE message to the masked robots in their bootloader.

    ``flash`` is (robots, 0x7000) uint8 and is written in place. Returns two masks: robots
    that wrote a page now, and robots whose written-page count reached the total (they start
    the new program).
    """
    none = np.zeros_like(mask)
    page, offset = data[0], data[1]
    if offset > PAGE_WORDS - 1 or page >= MAX_PAGES or not mask.any():
        return none, none
    words = np.frombuffer(bytes(data[2:8]), dtype="<u2")
    changed = mask & (boot.page_address != page)
    boot.page_address[mask] = page
    boot.byte_count[changed] = 0
    rows = np.flatnonzero(mask)
    boot.buffer[rows, offset : offset + 3] = words
    boot.byte_count[mask] += BYTES_PER_PART
    wrote = mask & (boot.byte_count >= PAGE_BYTES) & ~boot.written[:, page]
    if wrote.any():
        rows = np.flatnonzero(wrote)
        page_bytes = boot.buffer[rows, :PAGE_WORDS].astype("<u2").view(np.uint8)
        flash[rows, page * PAGE_BYTES : (page + 1) * PAGE_BYTES] = page_bytes
        boot.written[rows, page] = True
        boot.page_count[rows] += 1
    done = wrote & (boot.page_count == boot.page_total)
    return wrote, done


def receive_page_total(boot: BootloaderState, mask: np.ndarray, total: int) -> np.ndarray:
    """Apply BOOTPGM_SIZE; returns the robots whose count already equals the new total."""
    boot.page_total[mask] = total
    return mask & (boot.page_count == boot.page_total)


def leaves_on_stray_message(boot: BootloaderState, mask: np.ndarray) -> np.ndarray:
    """Robots that return to their old program on a message the bootloader does not handle."""
    return mask & (boot.page_count == 0)

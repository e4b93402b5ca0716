"""Watching an upload through the camera: which tracked robots are still in their bootloader.

A robot in its bootloader shows blue (RGB(0,0,3) blinking while it waits, dim blue RGB(0,0,1)
while parts arrive) or steady green RGB(0,3,0) after writing a page; one that wrote every page
runs the new program, IDLE: a 1 ms green flash every 200 ms, too faint to read in a frame, so
its LED reads off. ``BootWatch`` reads the camera's LED codes during an upload: after a pass
it waits for frames of the quiet robots and names those still in the bootloader. A robot
counts as programmed once it was seen in the bootloader and then seen out of it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from station.backend.camera import CameraFeed
from station.backend.interface import Observation
from vision_tracker.led_reader import code_levels

MIN_CONFIDENCE = 0.5  # LED readings less sure than this are not used
PAGE_SHOWN_S = 0.15  # lab s after a page packet when the robots' LEDs show it (parts on air)
SETTLE_S = 0.3  # lab s after a pass before the LEDs tell (the OHC's last parts are on air)
READINGS = 2  # readings of each tracked robot wanted after a pass
WAIT_WALL_S = 5.0  # wall seconds to wait for them at most


def in_bootloader(code: np.ndarray) -> np.ndarray:
    """Whether LED codes show the bootloader: any blue, or the steady green of a page."""
    levels = code_levels(code)
    return (levels[..., 2] >= 1) | (levels[..., 1] == 3)


@dataclass
class BootWatch:
    """The LEDs of the tracked robots during one upload (read from ``feed``'s batches)."""

    feed: CameraFeed
    uids: tuple[int, ...]
    tracked: set[int] = field(default_factory=set)
    seen_in_boot: set[int] = field(default_factory=set)
    _readings: list[tuple[float, int, bool]] = field(default_factory=list)
    _latest_t: float = -float("inf")

    def take(self, timeout_s: float = 0.0) -> bool:
        """Read the batches the camera has tracked (waiting up to ``timeout_s`` wall s for
        one); True if any came."""
        got = False
        while (batch := self.feed.next_batch(timeout_s if not got else 0.0)) is not None:
            got = True
            self._latest_t = max(self._latest_t, batch.t_s)
            self.tracked.update(int(u) for u in batch.uid)
            if not isinstance(batch, Observation) or batch.led is None:
                continue
            sure = np.nan_to_num(batch.led_confidence, nan=-1.0) >= MIN_CONFIDENCE
            boot = in_bootloader(batch.led)
            for uid, ok, b in zip(batch.uid, sure, boot, strict=True):
                if ok:
                    self._readings.append((batch.t_s, int(uid), bool(b)))
                    if b:
                        self.seen_in_boot.add(int(uid))
        return got

    def frame_after(self, t_s: float, wall_s: float = 1.0) -> None:
        """Read batches until one stamped after ``t_s`` (lab s) came, or ``wall_s`` passed:
        during the first pass every page then shows each robot in its bootloader."""
        deadline = time.monotonic() + wall_s
        while self._latest_t < t_s and time.monotonic() < deadline:
            if self.feed.failure is not None:
                return
            self.take(0.05)

    def still_in_boot(self, pass_end_s: float) -> tuple[set[int], set[int]]:
        """After a pass that ended at ``pass_end_s`` (lab s): the tracked robots whose LED
        still shows the bootloader, and those whose LED could not be read since."""
        start = pass_end_s + SETTLE_S
        deadline = time.monotonic() + WAIT_WALL_S
        while True:
            self.take(0.05)
            counts = self._counts_since(start)
            if self.tracked and all(counts.get(u, 0) >= READINGS for u in self.tracked):
                break
            if time.monotonic() >= deadline or self.feed.failure is not None:
                break
        booting = {u for t, u, b in self._readings if t >= start and b}
        unread = {u for u in self.tracked if counts.get(u, 0) == 0}
        self._readings = [r for r in self._readings if r[0] >= start]
        return booting, unread

    def programmed(self, booting: set[int], unread: set[int]) -> dict[int, bool | None]:
        """Per robot of ``uids``: True when seen in the bootloader and now out of it, False
        when still in it or never seen entering it, None when not tracked or not read."""
        result: dict[int, bool | None] = {}
        for uid in self.uids:
            if uid not in self.tracked or uid in unread:
                result[uid] = None
            else:
                result[uid] = uid in self.seen_in_boot and uid not in booting
        return result

    def _counts_since(self, start: float) -> dict[int, int]:
        counts: dict[int, int] = {}
        for t, uid, _ in self._readings:
            if t >= start:
                counts[uid] = counts.get(uid, 0) + 1
        return counts

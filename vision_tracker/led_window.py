"""The LEDs seen over the last frames, per robot: how short flashes are found.

A 5 ms flash fills a sixth of a 30 ms exposure, and most frames miss it: one frame cannot
say a robot flashes, a run of them can. ``LedWindow`` keeps the last ``frames`` readings of
every robot (levels and confidence) and answers, for each robot, which colours it showed
in that window and how surely (``colours_seen``), and whether a channel lit up at all
(``flash_seen``: what upload verification asks of the bootloader's blue blink).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vision_tracker.led_reader import LedReading, led_code

CHANNELS = {"red": 0, "green": 1, "blue": 2}


@dataclass(frozen=True)
class ColourSeen:
    """A colour (kilolib code) a robot showed in the window: in how many frames, how surely
    at best, and when last (s)."""

    code: int
    frames: int
    confidence: float
    last_t_s: float


class LedWindow:
    """The last ``frames`` LED readings of the robots ``uids`` (thread-confined)."""

    def __init__(self, uids: np.ndarray, frames: int = 30) -> None:
        self.uids = np.asarray(uids, np.int64)
        self.frames = int(frames)
        n = len(self.uids)
        self._levels = np.full((self.frames, n, 3), np.nan)
        self._confidence = np.full((self.frames, n), np.nan)
        self._t = np.full(self.frames, np.nan)
        self._next = 0
        self._row = {int(u): i for i, u in enumerate(self.uids)}

    def add(self, t_s: float, uid: np.ndarray, reading: LedReading) -> None:
        """One frame's reading of the robots ``uid`` (others count as not read)."""
        slot = self._next % self.frames
        self._next += 1
        self._t[slot] = t_s
        self._levels[slot] = np.nan
        self._confidence[slot] = np.nan
        rows = np.array([self._row.get(int(u), -1) for u in np.asarray(uid)], np.int64)
        known = rows >= 0
        self._levels[slot, rows[known]] = reading.levels[known]
        self._confidence[slot, rows[known]] = reading.confidence[known]

    def colours_seen(self, min_confidence: float = 0.5) -> dict[int, list[ColourSeen]]:
        """Per robot (uid), the colours read at least ``min_confidence`` sure in the window,
        most frames first; a robot with none has an empty list."""
        read = np.nan_to_num(self._confidence, nan=-1.0) >= min_confidence
        codes = led_code(np.clip(np.rint(np.nan_to_num(self._levels)), 0, 3))
        seen: dict[int, list[ColourSeen]] = {}
        for i, uid in enumerate(self.uids):
            frames = np.flatnonzero(read[:, i])
            found = []
            for code in np.unique(codes[frames, i]):
                at = frames[codes[frames, i] == code]
                found.append(
                    ColourSeen(
                        int(code),
                        len(at),
                        float(self._confidence[at, i].max()),
                        float(self._t[at].max()),
                    )
                )
            seen[int(uid)] = sorted(found, key=lambda c: (-c.frames, c.code))
        return seen

    def flash_seen(self, channel: str = "blue", min_level: float = 0.3) -> dict[int, float]:
        """Per robot (uid), the brightest the channel (red, green or blue) was in the window,
        as a level (0..3; a flash of 5 ms in 30 ms at level 3 reads 0.5), when it reached
        ``min_level`` (else 0.0: no flash seen). ``channel`` names one of CHANNELS."""
        if channel not in CHANNELS:
            raise ValueError(f"channel must be one of {sorted(CHANNELS)}, not {channel!r}")
        levels = self._levels[:, :, CHANNELS[channel]]
        read = np.isfinite(levels).any(axis=0)
        peak = np.where(read, np.where(np.isfinite(levels), levels, -np.inf).max(axis=0), 0.0)
        peak = np.where(peak >= min_level, np.clip(peak, 0, 3), 0.0)
        return {int(u): float(p) for u, p in zip(self.uids, peak, strict=True)}

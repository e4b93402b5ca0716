"""Reading each robot's LED from a colour frame, where its pose puts the LED.

For every robot with a pose the reader integrates each channel over a small square on the
body around the LED (``LedConfig.offset_mm``, turned with the robot) and subtracts the same
square turned half a turn about the robot's centre (the back of the body): the tag, its
white margin and the body's edge are symmetric under that turn, so what is left is the
LED's glow. The glow is divided by the floor's brightness near the robot (per channel, so
gain, vignetting and white balance cancel) and by one level's glow (``level_energy``);
glow that reaches a neighbour's square (two LEDs face to face) is taken apart by solving the
robots' overlaps together. All robots at once: one remap of every sample, one small solve.
A level is read as kilolib's 0..3 per channel; the code is ``r | g << 2 | b << 4`` and its
confidence how near every channel's reading lies to a whole level (1: on it, 0: half way),
lowered by the share of the square that is saturated (glare) beyond what the back shows.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy.special import erf

FLOOR_STEP_PX = 24  # the floor's brightness is taken from every this-many pixels
FLOOR_MEDIAN_CELLS = 5  # ... as a median over this many of them each way
SATURATED = 254


class LedConfig(BaseModel):
    """Where a robot's LED sits (mm forward, mm left of its centre) and how its glow looks."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    offset_mm: tuple[float, float] = (14.5, 0.0)
    half_side_mm: float = Field(1.2, gt=0)  # half the side of the square read around the LED
    samples: int = Field(8, ge=2, le=32)  # per side of the square
    spot_mm: float = Field(0.7, gt=0)  # the glow's standard deviation on the body
    blur_mm: float = Field(0.0, ge=0)  # the camera's blur at the robots (sd, mm)
    level_energy: float = Field(1.0, gt=0)  # one level's glow in floor-white x mm^2
    window_frames: int = Field(30, ge=1)  # how many frames ``LedWindow`` remembers


@dataclass(frozen=True)
class LedReading:
    """LEDs read in one frame, per robot: levels (N, 3: r, g, b, real-valued), kilolib's
    code (N,) uint8 and its confidence (N,) in 0..1, NaN where a robot was not read."""

    levels: np.ndarray
    code: np.ndarray
    confidence: np.ndarray

    @staticmethod
    def unread(n: int) -> LedReading:
        """A reading of ``n`` robots of which none was read."""
        return LedReading(np.full((n, 3), np.nan), np.zeros(n, np.uint8), np.full(n, np.nan))


def led_code(levels: np.ndarray) -> np.ndarray:
    """kilolib's RGB code of levels (..., 3: r, g, b), each 0..3."""
    levels = np.asarray(levels, np.int64)
    return (levels[..., 0] | levels[..., 1] << 2 | levels[..., 2] << 4).astype(np.uint8)


def code_levels(code) -> np.ndarray:
    """The levels (..., 3: r, g, b) of kilolib RGB codes."""
    code = np.asarray(code, np.int64)
    return np.stack([code & 3, (code >> 2) & 3, (code >> 4) & 3], axis=-1)


class LedReader:
    """Reads LEDs from colour frames through an arena calibration's ``to_pixels``."""

    def __init__(self, config: LedConfig | None = None) -> None:
        self.config = c = config or LedConfig()
        half = c.half_side_mm
        self._step_mm = 2 * half / c.samples
        grid = (np.arange(c.samples) + 0.5) * self._step_mm - half
        self._grid = np.stack(np.meshgrid(grid, grid), axis=-1).reshape(-1, 2)  # (K*K, 2)

    def read(self, colour: np.ndarray, to_pixels, poses_mm: np.ndarray) -> LedReading:
        """The LEDs of robots at poses (N, 3: x_mm, y_mm, theta_rad; NaN: not read) in a
        BGR frame; ``to_pixels`` maps arena mm (..., 2) at the tag's height to frame px."""
        n = len(poses_mm)
        reading = LedReading.unread(n)
        rows = np.flatnonzero(np.all(np.isfinite(poses_mm), axis=1))
        if len(rows) == 0:
            return reading
        c = self.config
        x, y, theta = (poses_mm[rows, k] for k in range(3))
        cos, sin = np.cos(theta), np.sin(theta)
        turn = np.stack([np.stack([cos, -sin], -1), np.stack([sin, cos], -1)], -2)  # (M, 2, 2)
        centre = np.column_stack([x, y])
        led = centre + turn @ np.asarray(c.offset_mm)
        local = self._grid + np.asarray(c.offset_mm)  # (K*K, 2) in the robot's frame
        turned = np.stack(
            [
                cos[:, None] * local[:, 0] - sin[:, None] * local[:, 1],
                sin[:, None] * local[:, 0] + cos[:, None] * local[:, 1],
            ],
            axis=-1,
        )
        front, back = centre[:, None] + turned, centre[:, None] - turned
        pixels = to_pixels(np.concatenate([front, back]).reshape(-1, 2)).astype(np.float32)
        m, k2 = len(rows), len(local)
        maps = pixels.reshape(2 * m, k2, 2)
        sampled = cv2.remap(colour, maps[..., 0], maps[..., 1], cv2.INTER_LINEAR)
        sampled = sampled.reshape(2, m, k2, 3).astype(np.float64)
        floor = np.maximum(self._floor(colour, to_pixels(centre)), 1.0)  # (M, 3) b, g, r
        # the back is achromatic: its three channels (each in floor units) are one estimate
        area = self._step_mm**2 / c.level_energy
        front = sampled[0].sum(axis=1) / floor * area
        back = (sampled[1].sum(axis=1) / floor).mean(axis=1, keepdims=True) * area
        units = (front - back)[:, ::-1]  # r, g, b
        grid = maps[:m].reshape(m, c.samples, c.samples, 2)
        px_per_mm = np.hypot(*(grid[:, 0, 1] - grid[:, 0, 0]).T) / self._step_mm
        levels = _untangle(self._overlaps(centre, turn, led, px_per_mm), units)
        glare = ((sampled[0] >= SATURATED).any(-1) & ~(sampled[1] >= SATURATED).any(-1)).mean(1)
        whole = np.clip(np.rint(levels), 0, 3)
        near = np.clip(1 - 2 * np.abs(levels - whole), 0, 1).min(axis=1)
        reading.levels[rows] = levels
        reading.code[rows] = led_code(whole)
        reading.confidence[rows] = near * (1 - glare)
        return reading

    def _floor(self, colour: np.ndarray, centres_px: np.ndarray) -> np.ndarray:
        """The floor's brightness (M, 3: b, g, r) around each robot: a median of a coarse grid
        of the frame (robots cover too little of it to move the median)."""
        step = FLOOR_STEP_PX
        coarse = np.ascontiguousarray(colour[step // 2 :: step, step // 2 :: step])
        floor = cv2.medianBlur(coarse, FLOOR_MEDIAN_CELLS)
        h, w = floor.shape[:2]
        col = np.clip((centres_px[:, 0] // step).astype(np.int64), 0, w - 1)
        row = np.clip((centres_px[:, 1] // step).astype(np.int64), 0, h - 1)
        return floor[row, col].astype(np.float64)

    def _overlaps(self, centre, turn, led, px_per_mm: np.ndarray) -> np.ndarray:
        """M (M, M): the share of LED j's glow robot i reads (its front square less its back
        square), for a Gaussian spot of the configured spot and blur, and the blur of
        sampling the frame between its pixels (bilinear: a variance of 1/6 px^2). Only
        LEDs within reach of a robot's squares are worked out."""
        c = self.config
        interpolation = np.sqrt(1 / 6) / np.maximum(px_per_mm, 1e-6)
        spread = np.sqrt(c.spot_mm**2 + c.blur_mm**2 + interpolation**2) * np.sqrt(2)
        half = c.half_side_mm
        offset = np.asarray(c.offset_mm)
        reach = np.hypot(*offset) + 1.5 * half + 3 * spread.max()
        gap = led[None, :, :] - centre[:, None, :]
        i, j = np.nonzero(np.hypot(gap[..., 0], gap[..., 1]) < reach)
        d = gap[i, j]
        cos, sin = turn[i, 0, 0], turn[i, 1, 0]
        rel = np.column_stack([cos * d[:, 0] + sin * d[:, 1], -sin * d[:, 0] + cos * d[:, 1]])
        sigma = spread[i, None]

        def share(at: np.ndarray) -> np.ndarray:
            box = 0.5 * (erf((half - at) / sigma) + erf((half + at) / sigma))
            return box.prod(axis=-1)

        overlaps = np.zeros((len(centre), len(centre)))
        overlaps[i, j] = share(rel - offset) - share(rel + offset)
        return overlaps


def _untangle(overlaps: np.ndarray, units: np.ndarray, rounds: int = 4) -> np.ndarray:
    """Levels x (M, 3) with overlaps @ x = units, by Jacobi rounds: the overlaps are nearly
    diagonal (a neighbour's LED takes a small share), and element-wise sums stay fast on a
    busy machine where a threaded solver does not."""
    diagonal = np.diagonal(overlaps)[:, None]
    others = overlaps - np.diag(np.diagonal(overlaps))
    levels = units / diagonal
    for _ in range(rounds):
        levels = (units - (others[:, :, None] * levels[None]).sum(axis=1)) / diagonal
    return levels

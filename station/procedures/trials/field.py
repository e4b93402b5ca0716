"""The trial's light field as the station needs it: a background image and distances to its minimum.

Built-in fields have their global minimum at the arena's centre (Rosenbrock's at (a, a^2)
x unit); a moving or changing field's minima are its active events where they are at the
time asked (no event active: every robot is infinitely far). A light map's minimum is
every pixel of its lowest value; distances to that region are looked up in a distance map
of square cells (``MAP_CELL_MM``), so each sample costs one array lookup per robot.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from sim_backend.world.config import ArenaConfig, LightConfig
from sim_backend.world.light import LightField, image_field
from sim_backend.world.world import light_field_of
from station.errors import StationError
from station.procedures.trials.spec import FieldSpec

MAP_CELL_MM = 2.0
BACKGROUND_MM_PER_PX = 2.0


def light_field(spec: FieldSpec, arena: ArenaConfig) -> LightField:
    """The spec's light field over the arena (a light map is read as grey scale)."""
    size = (arena.width_mm, arena.height_mm)
    if spec.kind != "image":
        light = LightConfig(field=spec.kind, events=spec.events, rosenbrock=spec.rosenbrock)
        return light_field_of(light, size)
    return image_field(read_light_map(spec.image), size, spec.image_scale)


def read_light_map(path: str | Path | None) -> np.ndarray:
    """A light map image as grey levels; a missing or unreadable file is one error naming it."""
    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE) if path else None
    if image is None:
        raise StationError(f"field.image: cannot read a light map image from {path}")
    return image


def field_background(field: LightField, mm_per_px: float = BACKGROUND_MM_PER_PX) -> np.ndarray:
    """The field over the arena as an 8-bit image (row 0 at the top), for recordings."""
    width, height = field.arena_mm
    cols, rows = int(np.ceil(width / mm_per_px)), int(np.ceil(height / mm_per_px))
    xs = (np.arange(cols) + 0.5) * mm_per_px - width / 2
    ys = height / 2 - (np.arange(rows) + 0.5) * mm_per_px
    values = field.values(*np.meshgrid(xs, ys))
    span = max(float(values.max() - values.min()), 1e-9)
    return np.rint(255 * (values - values.min()) / span).astype(np.uint8)


@dataclass(frozen=True)
class MinimumDistance:
    """Distances (mm) from arena points to the field's global minimum (a point or a region)."""

    arena_mm: tuple[float, float]
    point_mm: tuple[float, float] | None  # a single minimum, or None: look up ``distance_map``
    distance_map: np.ndarray | None = None  # (rows, cols) mm, row 0 at the top edge
    moving: LightField | None = None  # a moving or changing field: its events at the time

    def __call__(self, x_mm: np.ndarray, y_mm: np.ndarray, t_s: float = 0.0) -> np.ndarray:
        """Distances (same shape as ``x_mm``) at ``t_s`` s; NaN where a position is NaN (a lost
        robot)."""
        x = np.asarray(x_mm, dtype=float)
        y = np.asarray(y_mm, dtype=float)
        if self.moving is not None:
            centres = self.moving.minima(t_s)
            if not len(centres):
                return np.where(np.isfinite(x) & np.isfinite(y), np.inf, np.nan)
            return np.hypot(x[..., None] - centres[:, 0], y[..., None] - centres[:, 1]).min(-1)
        if self.point_mm is not None:
            return np.hypot(x - self.point_mm[0], y - self.point_mm[1])
        rows, cols = self.distance_map.shape
        width, height = self.arena_mm
        known = np.isfinite(x) & np.isfinite(y)
        col = np.clip(((np.where(known, x, 0) + width / 2) / MAP_CELL_MM).astype(int), 0, cols - 1)
        row = np.clip(((height / 2 - np.where(known, y, 0)) / MAP_CELL_MM).astype(int), 0, rows - 1)
        return np.where(known, self.distance_map[row, col], np.nan)


def minimum_distance(field: LightField) -> MinimumDistance:
    """How far any arena point is from ``field``'s global minimum (at a time, if it moves)."""
    if field.timed:
        return MinimumDistance(field.arena_mm, None, moving=field)
    if field.kind != "image" or field.function is not None:
        return MinimumDistance(field.arena_mm, minimum_point(field))
    width, height = field.arena_mm
    cols, rows = int(np.ceil(width / MAP_CELL_MM)), int(np.ceil(height / MAP_CELL_MM))
    lowest = field.image == field.image.min()
    cells = cv2.resize(lowest.astype(np.uint8), (cols, rows), interpolation=cv2.INTER_NEAREST)
    if not cells.any():  # a minimum smaller than a cell: keep its cell
        r, c = np.unravel_index(np.argmax(lowest), lowest.shape)
        cells[int(r * rows / lowest.shape[0]), int(c * cols / lowest.shape[1])] = 1
    distance = cv2.distanceTransform(
        (1 - cells).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE
    )
    return MinimumDistance(field.arena_mm, None, distance.astype(np.float64) * MAP_CELL_MM)


def minimum_point(field: LightField) -> tuple[float, float]:
    """The field's global minimum as one point (mm): the arena's centre for the built-in
    fields (Rosenbrock's (a, a^2) x unit; a moving field's first event where it starts), the
    centroid of a light map's lowest pixels."""
    if field.timed:
        centres, _ = field.event_positions(0.0)
        return (float(centres[0, 0]), float(centres[0, 1]))
    if field.kind != "image" or field.function is not None:
        x, y = field.minima()[0]
        return (float(x), float(y))
    rows, cols = np.nonzero(field.image == field.image.min())
    height_px, width_px = field.image.shape
    width, height = field.arena_mm
    x = (cols.mean() + 0.5) / width_px * width - width / 2
    y = height / 2 - (rows.mean() + 0.5) / height_px * height
    return (float(x), float(y))

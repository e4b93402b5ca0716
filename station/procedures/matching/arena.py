"""The arena as figures and the recording draw it: the true field sampled over the arena."""

from __future__ import annotations

import numpy as np

from station.procedures.matching.context import MatchContext


def field_grid(
    context: MatchContext, mm_per_px: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The field over the arena at pixel centres: x (cols,), y (rows,) in mm and the values
    (rows, cols), row 0 at the arena's top edge (+y)."""
    width, height = context.arena_mm
    cols, rows = int(np.ceil(width / mm_per_px)), int(np.ceil(height / mm_per_px))
    xs = (np.arange(cols) + 0.5) * mm_per_px - width / 2
    ys = height / 2 - (np.arange(rows) + 0.5) * mm_per_px
    gx, gy = np.meshgrid(xs, ys)
    values = np.broadcast_to(np.asarray(context.field(gx, gy), dtype=float), gx.shape)
    return xs, ys, values


def field_image(context: MatchContext, mm_per_px: float) -> np.ndarray:
    """The field as an 8-bit grey image over the arena (row 0 at the top, low values dark)."""
    _, _, values = field_grid(context, mm_per_px)
    low, span = float(np.nanmin(values)), float(np.nanmax(values) - np.nanmin(values))
    return np.rint(255 * (values - low) / max(span, 1e-9)).astype(np.uint8)

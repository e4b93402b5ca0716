"""Spatial grid (counting sort into square cells) so neighbour search is not all pairs.

Cells are at least as wide as the largest interaction distance (the communication radius),
so every partner of a robot lies in the 3 x 3 cells around it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba

ALL_PAIRS_BELOW = 64  # robots per run under which a plain scan beats the grid


@dataclass(frozen=True)
class GridShape:
    """Cell layout over an arena: cell side (mm), columns, rows."""

    cell_mm: float
    cols: int
    rows: int

    @classmethod
    def for_arena(cls, width_mm: float, height_mm: float, reach_mm: float) -> GridShape:
        """Cells no narrower than ``reach_mm`` covering the arena."""
        cols = max(1, int(width_mm // reach_mm))
        rows = max(1, int(height_mm // reach_mm))
        cell = max(width_mm / cols, height_mm / rows)
        return cls(
            cell_mm=cell,
            cols=max(1, math.ceil(width_mm / cell)),
            rows=max(1, math.ceil(height_mm / cell)),
        )


@numba.njit(cache=True, error_model="numpy")
def build_grid(x, y, half_w, half_h, cell, cols, rows, cell_of, start, order):
    """Sort robots into cells: ``order[start[c]:start[c+1]]`` are the robots of cell c."""
    n = x.size
    start[:] = 0
    for i in range(n):
        cx = int((x[i] + half_w) / cell)
        cy = int((y[i] + half_h) / cell)
        cx = min(max(cx, 0), cols - 1)
        cy = min(max(cy, 0), rows - 1)
        c = cy * cols + cx
        cell_of[i] = c
        start[c + 1] += 1
    for c in range(cols * rows):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    for i in range(n):
        c = cell_of[i]
        order[fill[c]] = i
        fill[c] += 1

"""Spatial grid (counting sort into square cells) so neighbour search is not all pairs.

Cells are at least as wide as the largest interaction distance (the communication radius),
so every partner of a robot lies in the 3 x 3 cells around it. Robots are sorted by cell, so
the robots of consecutive cells of a row are consecutive in ``order``: a row of the 3 x 3
block is one span (``row_span``), visited in the same order as cell by cell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba

ALL_PAIRS_BELOW = 64  # robots per run under which a plain scan beats the grid


def start_entries(cells: int) -> int:
    """The length of a grid's ``start`` array for ``cells`` cells (see ``build_grid``)."""
    return cells + 2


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


@numba.njit(cache=True, inline="always", error_model="numpy")
def cell_at(x, y, half_w, half_h, cell, cols, rows):
    """The cell holding point (x, y) (mm); points outside the arena go to the nearest cell."""
    cx = int((x + half_w) / cell)
    cy = int((y + half_h) / cell)
    cx = min(max(cx, 0), cols - 1)
    cy = min(max(cy, 0), rows - 1)
    return cy * cols + cx


@numba.njit(cache=True, error_model="numpy")
def sort_into_cells(cell_of, cols, rows, start, order):
    """Counting sort of the robots by ``cell_of``: ``order[start[c]:start[c+1]]`` are the
    robots of cell c, in increasing index. ``start`` has ``start_entries(cells)`` entries
    and is its own scratch: counts go two ahead, each cell's cursor one ahead."""
    cells = cols * rows
    start[:] = 0
    for i in range(cell_of.size):
        start[cell_of[i] + 2] += 1
    for c in range(2, cells + 2):
        start[c] += start[c - 1]
    for i in range(cell_of.size):
        c = cell_of[i] + 1
        order[start[c]] = i
        start[c] += 1


@numba.njit(cache=True, error_model="numpy")
def build_grid(x, y, half_w, half_h, cell, cols, rows, cell_of, start, order):
    """Sort robots into cells: ``order[start[c]:start[c+1]]`` are the robots of cell c."""
    for i in range(x.size):
        cell_of[i] = cell_at(x[i], y[i], half_w, half_h, cell, cols, rows)
    sort_into_cells(cell_of, cols, rows, start, order)


@numba.njit(cache=True, error_model="numpy")
def refresh_grid(x, y, half_w, half_h, cell, cols, rows, cell_of, start, order):
    """``build_grid`` for a grid kept from step to step: the sort is redone only when a robot
    changed cell (or the grid was never built: a fresh ``start`` is all zeros), and gives
    the same grid as a full build."""
    changed = start[cols * rows] != x.size
    for i in range(x.size):
        c = cell_at(x[i], y[i], half_w, half_h, cell, cols, rows)
        changed |= c != cell_of[i]
        cell_of[i] = c
    if changed:
        sort_into_cells(cell_of, cols, rows, start, order)


@numba.njit(cache=True, inline="always", error_model="numpy")
def row_span(start, cols, row, cx):
    """Where in ``order`` the robots of cells cx-1 .. cx+1 of ``row`` are (first, end)."""
    first = row * cols + max(cx - 1, 0)
    last = row * cols + min(cx + 1, cols - 1)
    return start[first], start[last + 1]

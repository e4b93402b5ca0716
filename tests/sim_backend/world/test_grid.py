"""The spatial grid: each cell's robots in index order, kept up to date step to step."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_backend.world.grid import (
    GridShape,
    build_grid,
    refresh_grid,
    row_span,
    start_entries,
)

ARENA = (600.0, 400.0)
SHAPE = GridShape.for_arena(*ARENA, 72.0)


def empty_grid(n: int):
    """Arrays of a grid never built: cell_of, start, order."""
    cells = SHAPE.cols * SHAPE.rows
    return np.zeros(n, np.int64), np.zeros(start_entries(cells), np.int64), np.zeros(n, np.int64)


def grid_of(x, y, arrays, update=build_grid):
    update(x, y, ARENA[0] / 2, ARENA[1] / 2, SHAPE.cell_mm, SHAPE.cols, SHAPE.rows, *arrays)
    return arrays


positions = st.lists(st.tuples(st.floats(-300, 300), st.floats(-200, 200)), min_size=1, max_size=80)


@given(positions)
@settings(max_examples=60, deadline=None)
def test_each_cell_lists_its_robots_in_index_order(points):
    x, y = np.array(points).T.copy()
    cell_of, start, order = grid_of(x, y, empty_grid(x.size))
    for c in range(SHAPE.cols * SHAPE.rows):
        members = order[start[c] : start[c + 1]]
        assert members.tolist() == np.flatnonzero(cell_of == c).tolist()


@given(positions, st.lists(st.tuples(st.floats(-80, 80), st.floats(-80, 80)), min_size=80))
@settings(max_examples=60, deadline=None)
def test_a_grid_kept_from_step_to_step_equals_a_fresh_one(points, moves):
    x, y = np.array(points).T.copy()
    kept = grid_of(x, y, empty_grid(x.size), refresh_grid)
    dx, dy = np.array(moves[: x.size]).T
    for step in range(3):  # moves, then no move, then moves back
        x, y = (x + dx, y + dy) if step == 0 else (x - dx, y - dy) if step == 2 else (x, y)
        x, y = np.clip(x, -300, 300), np.clip(y, -200, 200)
        kept = grid_of(x, y, kept, refresh_grid)
        fresh = grid_of(x, y, empty_grid(x.size))
        for a, b in zip(kept, fresh, strict=True):
            assert np.array_equal(a, b)


@given(positions, st.integers(0, 7), st.integers(0, 5))
@settings(max_examples=60, deadline=None)
def test_a_row_span_holds_the_three_cells_in_order(points, cx, row):
    x, y = np.array(points).T.copy()
    cell_of, start, order = grid_of(x, y, empty_grid(x.size))
    cx, row = min(cx, SHAPE.cols - 1), min(row, SHAPE.rows - 1)
    first, end = row_span(start, SHAPE.cols, row, cx)
    cells = [row * SHAPE.cols + c for c in range(max(cx - 1, 0), min(cx + 2, SHAPE.cols))]
    expected = [i for c in cells for i in order[start[c] : start[c + 1]]]
    assert order[first:end].tolist() == expected

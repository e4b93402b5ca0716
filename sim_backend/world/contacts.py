"""Body contacts and walls: overlapping robots are pushed apart every tick, robots stay in.

An overlap is split between the two robots; a stopped robot takes ``push_displacement``
times the share of a moving one, so a moving robot pushes a stopped one (the thesis reports
searchers pushing successful robots off the spot). Passes repeat until no overlap is left
(or the configured number of passes).
"""

from __future__ import annotations

import math

import numba
import numpy as np

OVERLAP_TOLERANCE_MM = 1e-4


@numba.njit(cache=True, inline="always", error_model="numpy")
def _separate(i, j, x, y, moving, diameter, push):
    """Push robots i and j apart if they overlap; returns the overlap found (mm)."""
    dx = x[j] - x[i]
    dy = y[j] - y[i]
    d2 = dx * dx + dy * dy
    if d2 >= diameter * diameter:
        return 0.0
    d = math.sqrt(d2)
    if d > 1e-9:
        ux, uy = dx / d, dy / d
    else:
        ux, uy = (1.0, 0.0) if i < j else (-1.0, 0.0)
    wi = 1.0 if moving[i] else push
    wj = 1.0 if moving[j] else push
    total = wi + wj
    if total <= 0.0:
        wi = wj = total = 1.0
    overlap = diameter - d
    si = overlap * wi / total
    sj = overlap * wj / total
    x[i] -= si * ux
    y[i] -= si * uy
    x[j] += sj * ux
    y[j] += sj * uy
    return overlap


@numba.njit(cache=True, inline="always", error_model="numpy")
def _walls(x, y, half_w, half_h, radius, touched):
    """Clamp every centre inside the walls; marks clamped robots and returns how many."""
    clamped = 0
    for i in range(x.size):
        cx = min(max(x[i], -half_w + radius), half_w - radius)
        cy = min(max(y[i], -half_h + radius), half_h - radius)
        if cx != x[i] or cy != y[i]:
            x[i], y[i] = cx, cy
            touched[i] = True
            clamped += 1
    return clamped


@numba.njit(cache=True, inline="always", error_model="numpy")
def sort_by_x(x, order):
    """Insertion sort of ``order`` by x (nearly sorted from the previous tick: about linear)."""
    for a in range(1, order.size):
        k = order[a]
        key = x[k]
        b = a - 1
        while b >= 0 and x[order[b]] > key:
            order[b + 1] = order[b]
            b -= 1
        order[b + 1] = k


@numba.njit(cache=True, error_model="numpy")
def resolve_contacts(
    x,
    y,
    moving,
    diameter,
    push,
    half_w,
    half_h,
    passes,
    use_grid,
    cols,
    rows,
    cell_of,
    start,
    order,
):
    """Resolve overlaps and walls in place: grid cells from ``build_grid``, or (few robots) a
    sweep along x over ``order``, a permutation of the robots kept sorted from tick to tick."""
    n = x.size
    active = np.ones(n, np.bool_)
    touched = np.zeros(n, np.bool_)
    _walls(x, y, half_w, half_h, 0.5 * diameter, touched)
    if not use_grid:
        for _ in range(passes):
            sort_by_x(x, order)
            worst = 0.0
            for a in range(n):
                i = order[a]
                for b in range(a + 1, n):
                    j = order[b]
                    if x[j] - x[i] >= diameter:
                        break
                    worst = max(worst, _separate(i, j, x, y, moving, diameter, push))
            clamped = _walls(x, y, half_w, half_h, 0.5 * diameter, touched)
            if worst <= OVERLAP_TOLERANCE_MM and clamped == 0:
                return
        return
    # Grid: after the first pass only robots moved by a contact or a wall (against all their
    # neighbours) are checked again.
    touched[:] = False
    for _ in range(passes):
        worst = 0.0
        for i in range(n):
            if not active[i]:
                continue
            c = cell_of[i]
            cx = c % cols
            cy = c // cols
            for ny in range(max(cy - 1, 0), min(cy + 2, rows)):
                for nx in range(max(cx - 1, 0), min(cx + 2, cols)):
                    nc = ny * cols + nx
                    for k in range(start[nc], start[nc + 1]):
                        j = order[k]
                        if j == i or (active[j] and j < i):
                            continue
                        overlap = _separate(i, j, x, y, moving, diameter, push)
                        if overlap > 0.0:
                            touched[i] = True
                            touched[j] = True
                            worst = max(worst, overlap)
        clamped = _walls(x, y, half_w, half_h, 0.5 * diameter, touched)
        if worst <= OVERLAP_TOLERANCE_MM and clamped == 0:
            return
        active[:] = touched
        touched[:] = False


@numba.njit(cache=True, error_model="numpy")
def max_overlap(x, y, diameter):
    """The largest overlap (mm) between any two robots of one run (all pairs; for checks)."""
    worst = 0.0
    for i in range(x.size):
        for j in range(i + 1, x.size):
            d = math.hypot(x[j] - x[i], y[j] - y[i])
            worst = max(worst, diameter - d)
    return worst

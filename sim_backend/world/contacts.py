"""Body contacts and walls: overlapping robots are pushed apart every tick, robots stay in.

An overlap is split between the two robots; a stopped robot takes ``push_displacement``
times the share of a moving one, so a moving robot pushes a stopped one (the thesis reports
searchers pushing successful robots off the spot). Passes repeat until no overlap is left
(or the configured number of passes).
"""

from __future__ import annotations

import math

import numba

OVERLAP_TOLERANCE_MM = 1e-3
# Pairs are pushed apart by a little more than their overlap (leaving a gap of a fifth of
# it, under 0.1 mm), which makes jams of several robots settle in far fewer passes.
OVER_RELAXATION = 1.2


MOVING, ACTIVE, TOUCHED = 1, 2, 4  # bits of a robot's contact flags
SWEEP_MARGIN_MM = 2.0  # slack for robots moved since the sort along x


@numba.njit(cache=True, inline="always", error_model="numpy")
def _separate(i, j, x, y, flags, diameter, push, half_w, half_h):
    """Push robots i and j apart if they overlap; returns the overlap found (mm).

    A robot that the push would drive through a wall stays put and the other takes the whole
    separation (a robot pinned against a wall cannot give way)."""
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
    wi = 1.0 if flags[i] & MOVING else push
    wj = 1.0 if flags[j] & MOVING else push
    total = wi + wj
    if total <= 0.0:
        wi = wj = total = 1.0
    overlap = diameter - d
    push_apart = overlap * OVER_RELAXATION
    si = push_apart * wi / total
    sj = push_apart * wj / total
    lim_x = half_w - 0.5 * diameter
    lim_y = half_h - 0.5 * diameter
    pinned_i = abs(x[i] - si * ux) > lim_x or abs(y[i] - si * uy) > lim_y
    pinned_j = abs(x[j] + sj * ux) > lim_x or abs(y[j] + sj * uy) > lim_y
    if pinned_i and not pinned_j:
        si, sj = 0.0, push_apart
    elif pinned_j and not pinned_i:
        si, sj = push_apart, 0.0
    x[i] -= si * ux
    y[i] -= si * uy
    x[j] += sj * ux
    y[j] += sj * uy
    flags[i] |= TOUCHED
    flags[j] |= TOUCHED
    return overlap


@numba.njit(cache=True, inline="always", error_model="numpy")
def _walls(x, y, half_w, half_h, radius, flags):
    """Clamp every centre inside the walls; marks clamped robots, returns the largest clamp (mm)."""
    largest = 0.0
    for i in range(x.size):
        cx = min(max(x[i], -half_w + radius), half_w - radius)
        cy = min(max(y[i], -half_h + radius), half_h - radius)
        if cx != x[i] or cy != y[i]:
            largest = max(largest, abs(cx - x[i]) + abs(cy - y[i]))
            x[i], y[i] = cx, cy
            flags[i] |= TOUCHED
    return largest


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


@numba.njit(cache=True, inline="always", error_model="numpy")
def _next_pass(flags):
    """Robots touched in this pass become the active ones of the next."""
    for i in range(flags.size):
        f = flags[i] & MOVING
        if flags[i] & TOUCHED:
            f |= ACTIVE
        flags[i] = f


@numba.njit(cache=True, error_model="numpy")
def resolve_contacts(x, y, flags, diameter, push, half_w, half_h, passes, use_grid, cols, rows, cell_of, start, order):  # fmt: skip
    """Resolve overlaps and walls in place, pass after pass until none is left.

    Neighbours come from the grid cells of ``build_grid`` or, for few robots, from a sweep
    along x over ``order`` (a permutation kept sorted from tick to tick; ``cell_of`` then
    holds each robot's rank). After the first pass only robots moved by a contact or a wall
    are checked again. ``flags`` holds the MOVING bit of each robot (and scratch bits).
    """
    n = x.size
    for i in range(n):
        flags[i] = (flags[i] & MOVING) | ACTIVE
    _walls(x, y, half_w, half_h, 0.5 * diameter, flags)
    if not use_grid:
        sort_by_x(x, order)
        for a in range(n):
            cell_of[order[a]] = a
    reach = diameter + SWEEP_MARGIN_MM
    for _ in range(passes):
        worst = 0.0
        for i in range(n):
            if not flags[i] & ACTIVE:
                continue
            if use_grid:
                c = cell_of[i]
                cx = c % cols
                cy = c // cols
                for ny in range(max(cy - 1, 0), min(cy + 2, rows)):
                    for nx in range(max(cx - 1, 0), min(cx + 2, cols)):
                        nc = ny * cols + nx
                        for k in range(start[nc], start[nc + 1]):
                            j = order[k]
                            if j == i or (flags[j] & ACTIVE and j < i):
                                continue
                            worst = max(
                                worst, _separate(i, j, x, y, flags, diameter, push, half_w, half_h)
                            )
            else:
                a = cell_of[i]
                for b in range(a + 1, n):
                    j = order[b]
                    if x[j] - x[i] >= reach:
                        break
                    if flags[j] & ACTIVE and j < i:
                        continue
                    worst = max(worst, _separate(i, j, x, y, flags, diameter, push, half_w, half_h))
                for b in range(a - 1, -1, -1):
                    j = order[b]
                    if x[i] - x[j] >= reach:
                        break
                    if flags[j] & ACTIVE and j < i:
                        continue
                    worst = max(worst, _separate(i, j, x, y, flags, diameter, push, half_w, half_h))
        clamped = _walls(x, y, half_w, half_h, 0.5 * diameter, flags)
        if worst <= OVERLAP_TOLERANCE_MM and clamped <= OVERLAP_TOLERANCE_MM:
            return
        _next_pass(flags)


@numba.njit(cache=True, error_model="numpy")
def max_overlap(x, y, diameter):
    """The largest overlap (mm) between any two robots of one run (all pairs; for checks)."""
    worst = 0.0
    for i in range(x.size):
        for j in range(i + 1, x.size):
            d = math.hypot(x[j] - x[i], y[j] - y[i])
            worst = max(worst, diameter - d)
    return worst

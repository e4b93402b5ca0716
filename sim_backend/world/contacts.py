"""Body contacts and walls: overlapping robots are pushed apart every step, robots stay in.

Our rule (``resolve_contacts``): an overlap is split between the two robots; a stopped robot
takes ``push_displacement`` times the share of a moving one, so a moving robot pushes a
stopped one (the thesis reports searchers pushing successful robots off the spot). Passes
repeat until no overlap is left (or the configured number of passes). Kilombo's rule
(``push_pairs``): one pass over the pairs, each overlapping pair moving apart by 1 mm each
along the centre line, a still robot (both motors off) by ``push_displacement`` when the
other's motors are on; overlaps may remain. Kilombo's grid search (``useGrid``, its default)
lists each pair for both robots, so a pair still touching after its first push is pushed
again from its other robot: up to twice per step (``contacts.pair_pushes``). Walls are optional (Kilombo has none).
"""

from __future__ import annotations

import math

import numba

from sim_backend.world.grid import row_span
from sim_backend.world.jit import NO_REFCOUNT

OVERLAP_TOLERANCE_MM = 1e-3
# Pairs are pushed apart by a little more than their overlap (leaving a gap of a fifth of
# it, under 0.1 mm), which makes jams of several robots settle in far fewer passes.
OVER_RELAXATION = 1.2


MOVING, ACTIVE, TOUCHED = 1, 2, 4  # bits of a robot's contact flags
SWEEP_MARGIN_MM = 2.0  # slack for robots moved since the sort along x


@numba.njit(cache=True, inline="always", error_model="numpy")
def _separate(i, j, x, y, flags, diameter, push, half_w, half_h, walls):
    """Push robots i and j apart if they overlap; returns the overlap found (mm).

    With walls, a robot that the push would drive through a wall stays put and the other
    takes the whole separation (a robot pinned against a wall cannot give way)."""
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
    if walls:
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


@numba.njit(**NO_REFCOUNT)
def resolve_contacts(x, y, flags, diameter, push, half_w, half_h, passes, use_grid, cols, rows, cell_of, start, order, walls=True):  # fmt: skip
    """Resolve overlaps (and walls, if any) in place, pass after pass until none is left.

    Neighbours come from the grid cells of ``build_grid`` or, for few robots, from a sweep
    along x over ``order`` (a permutation kept sorted from tick to tick; ``cell_of`` then
    holds each robot's rank). After the first pass only robots moved by a contact or a wall
    are checked again. ``flags`` holds the MOVING bit of each robot (and scratch bits).
    """
    n = x.size
    for i in range(n):
        flags[i] = (flags[i] & MOVING) | ACTIVE
    if walls:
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
                    first, end = row_span(start, cols, ny, cx)
                    for k in range(first, end):
                        j = order[k]
                        if j == i or (flags[j] & ACTIVE and j < i):
                            continue
                        worst = max(
                            worst,
                            _separate(i, j, x, y, flags, diameter, push, half_w, half_h, walls),
                        )
            else:
                a = cell_of[i]
                for b in range(a + 1, n):
                    j = order[b]
                    if x[j] - x[i] >= reach:
                        break
                    if flags[j] & ACTIVE and j < i:
                        continue
                    worst = max(
                        worst, _separate(i, j, x, y, flags, diameter, push, half_w, half_h, walls)
                    )
                for b in range(a - 1, -1, -1):
                    j = order[b]
                    if x[i] - x[j] >= reach:
                        break
                    if flags[j] & ACTIVE and j < i:
                        continue
                    worst = max(
                        worst, _separate(i, j, x, y, flags, diameter, push, half_w, half_h, walls)
                    )
        clamped = _walls(x, y, half_w, half_h, 0.5 * diameter, flags) if walls else 0.0
        if worst <= OVERLAP_TOLERANCE_MM and clamped <= OVERLAP_TOLERANCE_MM:
            return
        _next_pass(flags)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _push_pair(i, j, x, y, motors, diameter, push):
    """Kilombo's separation of one pair: 1 mm each, a still robot pushed by ``push``."""
    dx = x[j] - x[i]
    dy = y[j] - y[i]
    if dx * dx + dy * dy >= diameter * diameter:
        return
    d = math.sqrt(dx * dx + dy * dy)
    ux, uy = (dx / d, dy / d) if d > 1e-6 else (1.0, 0.0)
    on_i = motors[i, 0] != 0 or motors[i, 1] != 0
    on_j = motors[j, 0] != 0 or motors[j, 1] != 0
    pi = push if (on_j and not on_i) else 1.0
    pj = push if (on_i and not on_j) else 1.0
    x[i] -= pi * ux
    y[i] -= pi * uy
    x[j] += pj * ux
    y[j] += pj * uy


@numba.njit(**NO_REFCOUNT)
def push_pairs(x, y, motors, diameter, push, half_w, half_h, walls, twice, use_grid, cols, rows, cell_of, start, order):  # fmt: skip
    """Kilombo's collision rule, in place: every touching pair pushed apart once (i before
    j), or, ``twice``, from each of its robots in turn as Kilombo's grid search does (robot
    i ascending, each of its neighbours j in turn, pushed again while still touching); then
    the walls.

    Few robots: pairs in Kilombo's order (i ascending, then j ascending). Many: the pairs of
    the grid cells of ``build_grid`` (i ascending, its neighbours cell by cell)."""
    n = x.size
    if use_grid:
        for i in range(n):
            c = cell_of[i]
            cx = c % cols
            cy = c // cols
            for ny in range(max(cy - 1, 0), min(cy + 2, rows)):
                first, end = row_span(start, cols, ny, cx)
                for k in range(first, end):
                    j = order[k]
                    if j > i or (twice and j != i):
                        _push_pair(i, j, x, y, motors, diameter, push)
    else:
        for i in range(n):
            xi = x[i]
            for j in range(0 if twice else i + 1, n):
                dx = x[j] - xi
                if j != i and dx < diameter and dx > -diameter:  # farther along x: no touch
                    _push_pair(i, j, x, y, motors, diameter, push)
                    xi = x[i]
    if walls:
        radius = 0.5 * diameter
        for i in range(n):
            x[i] = min(max(x[i], -half_w + radius), half_w - radius)
            y[i] = min(max(y[i], -half_h + radius), half_h - radius)


@numba.njit(cache=True, error_model="numpy")
def max_overlap(x, y, diameter):
    """The largest overlap (mm) between any two robots of one run (all pairs; for checks)."""
    worst = 0.0
    for i in range(x.size):
        for j in range(i + 1, x.size):
            d = math.hypot(x[j] - x[i], y[j] - y[i])
            worst = max(worst, diameter - d)
    return worst

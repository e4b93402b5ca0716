"""Obstacles inside the arena: axis-aligned rectangles that bodies cannot enter and IR cannot cross.

The kernels find them at the end of the packed float parameters (``wp[N_WP:]``, 4 floats each:
x_min, y_min, x_max, y_max; ``ip[I_OBSTACLES]`` of them). A body overlapping one is moved
out along the shortest way; a message whose straight path crosses one is lost.
"""

from __future__ import annotations

import numba
import numpy as np

from sim_backend.world.jit import NO_REFCOUNT
from sim_backend.world.packing import I_OBSTACLES, N_WP


def pack_obstacles(obstacles) -> np.ndarray:
    """Rectangles (x_min, y_min, x_max, y_max) as the flat floats appended to wp."""
    return np.asarray(obstacles, dtype=float).reshape(-1)


@numba.njit(**NO_REFCOUNT)
def push_out(x, y, radius, x0, y0, x1, y1):
    """(x, y) moved so that a body of ``radius`` no longer overlaps the rectangle."""
    cx = min(max(x, x0), x1)
    cy = min(max(y, y0), y1)
    dx = x - cx
    dy = y - cy
    d2 = dx * dx + dy * dy
    if d2 >= radius * radius:
        return x, y
    if d2 > 0.0:  # centre outside: move along the normal from the nearest point
        d = d2**0.5
        return cx + dx * radius / d, cy + dy * radius / d
    # centre inside: out through the nearest side
    left, right, below, above = x - x0, x1 - x, y - y0, y1 - y
    least = min(left, right, below, above)
    if least == left:
        return x0 - radius, y
    if least == right:
        return x1 + radius, y
    if least == below:
        return x, y0 - radius
    return x, y1 + radius


@numba.njit(**NO_REFCOUNT)
def keep_out(x, y, radius, wp, ip):
    """Every body of one run (x, y: (robots,)) moved out of every obstacle."""
    for k in range(ip[I_OBSTACLES]):
        b = N_WP + 4 * k
        x0, y0, x1, y1 = wp[b], wp[b + 1], wp[b + 2], wp[b + 3]
        for i in range(x.size):
            x[i], y[i] = push_out(x[i], y[i], radius, x0, y0, x1, y1)


@numba.njit(**NO_REFCOUNT)
def segment_blocked(ax, ay, bx, by, wp, ip):
    """Whether the segment from (ax, ay) to (bx, by) crosses an obstacle (slab test)."""
    dx = bx - ax
    dy = by - ay
    for k in range(ip[I_OBSTACLES]):
        b = N_WP + 4 * k
        lo, hi = 0.0, 1.0
        inside = True
        for axis in range(2):
            p = ax if axis == 0 else ay
            d = dx if axis == 0 else dy
            low = wp[b + axis]
            high = wp[b + 2 + axis]
            if d == 0.0:
                if p < low or p > high:
                    inside = False
                    break
            else:
                t0 = (low - p) / d
                t1 = (high - p) / d
                if t0 > t1:
                    t0, t1 = t1, t0
                lo = max(lo, t0)
                hi = min(hi, t1)
                if lo > hi:
                    inside = False
                    break
        if inside:
            return True
    return False


def overlapping(x: np.ndarray, y: np.ndarray, radius: float, obstacles) -> np.ndarray:
    """Which bodies of ``radius`` at (x, y) overlap one of ``obstacles`` (numpy, any shape)."""
    hit = np.zeros(np.shape(x), bool)
    for x0, y0, x1, y1 in obstacles:
        dx = x - np.clip(x, x0, x1)
        dy = y - np.clip(y, y0, y1)
        hit |= dx * dx + dy * dy < radius * radius
    return hit

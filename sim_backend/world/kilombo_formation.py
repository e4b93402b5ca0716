"""Kilombo's start formations, placed as its ``distribution.c`` places them.

Kilombo creates its robots first (each draws its transmit phase, ``rand() % 15``), then places
them: ``random`` at integer coordinates ``rand() % w - w/2`` on each axis of a ``w x h`` box
around the origin (``distributePercent`` x ``displayWidth``/``displayHeight``: 100 x 100 mm
by default), overlaps included, heading ``2 pi rand() / RAND_MAX``; ``line`` 60 mm apart
from ``-40 (n - 1)`` on the x axis, ``rline`` 50 mm apart in reverse order; ``pile``,
``random_pile`` and ``ellipse`` in rings around the origin; ``circle`` on one ring, each
facing 45 degrees off its radius. Kilombo computes the rings in single precision, as here.

Kilombo's heading is a compass angle (0 along +y, growing clockwise, its robots moving by
``(sin d, cos d)``); ours grows counter-clockwise from +x, so theta = pi/2 - d.
"""

from __future__ import annotations

import math

import numpy as np

from sim_backend.world.glibc_rand import RAND_MAX, rand_draws

KILOMBO_RADIUS_MM = 17.0
TX_PERIOD_TICKS = 15
KILOMBO_FORMATIONS = ("random", "line", "rline", "pile", "random_pile", "circle", "ellipse")
_F32 = np.float32
_QUARTER = math.pi / 4


def kilombo_heading(direction) -> np.ndarray:
    """Our heading (rad, counter-clockwise from +x, in (-pi, pi]) of Kilombo's compass angle."""
    theta = math.pi / 2 - np.asarray(direction, dtype=float)
    return math.pi - np.mod(math.pi - theta, 2 * math.pi)


def random_box(display: int, percent: float = 0.2) -> int:
    """The side (mm) of Kilombo's random box along one axis: (int)(percent x display),
    computed in single precision as Kilombo does."""
    return int(_F32(percent) * _F32(display))


def _random(robots: int, seed: int, box: tuple[int, int]) -> np.ndarray:
    """``distribute_rand``: three draws per robot after the robots' own phase draws."""
    w, h = box
    draws = rand_draws(seed, robots + 3 * robots)[robots:].reshape(robots, 3)
    x = draws[:, 0] % w - w // 2
    y = draws[:, 1] % h - h // 2
    direction = 2 * math.pi * draws[:, 2].astype(_F32).astype(float) / float(_F32(RAND_MAX))
    return np.column_stack([x.astype(float), y.astype(float), kilombo_heading(direction)])


def _ring_layout(robots: int, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Each robot's ring radius and angle in Kilombo's concentric piles (single precision):
    one robot at the centre, then rings ``2 b + b/3`` apart of ``(int)(pi R / b)`` robots."""
    b = _F32(spacing)
    step = _F32(_F32(2) * b + b / _F32(3))
    radii, angles = [np.zeros(1, _F32)], [np.zeros(1, _F32)]
    placed, radius = 1, _F32(0)
    while placed < robots:
        radius = _F32(radius + step)
        count = int(math.pi * float(radius) / float(b))
        delta = _F32(2 * math.pi / count)
        take = min(count, robots - placed)
        theta = np.concatenate([[_F32(0)], np.cumsum(np.full(take - 1, delta, _F32), dtype=_F32)])
        radii.append(np.full(take, radius, _F32))
        angles.append(theta.astype(_F32))
        placed += take
    return np.concatenate(radii)[:robots], np.concatenate(angles)[:robots]


def _rings(robots: int, spacing: float, y_scale: float, directions: np.ndarray | None):
    """Robots on Kilombo's rings; facing 45 degrees anticlockwise of the radius (compass
    theta - pi/4) unless ``directions`` are given."""
    radius, theta = _ring_layout(robots, spacing)
    r64, t64 = radius.astype(float), theta.astype(float)
    x = (r64 * np.sin(t64)).astype(_F32)
    y = (y_scale * r64 * np.cos(t64)).astype(_F32)
    if directions is None:
        directions = (t64 - _QUARTER).astype(_F32).astype(float)
    return np.column_stack([x.astype(float), y.astype(float), kilombo_heading(directions)])


def _random_directions(robots: int, seed: int) -> np.ndarray:
    """``random_pile``'s headings: one draw per robot after the phase draws, in single precision."""
    draws = rand_draws(seed, 2 * robots)[robots:]
    return (draws.astype(_F32) / _F32(RAND_MAX)).astype(float) * (2 * math.pi)


def _circle(robots: int) -> np.ndarray:
    """``distribute_circle``: one ring of radius n x 1.8 r / pi, robot 0 on +y."""
    b = _F32(1.8 * KILOMBO_RADIUS_MM)
    radius = _F32(float(_F32(robots) * b) / math.pi)
    delta = _F32(2 * math.pi / robots)
    theta = np.concatenate([[_F32(0)], np.cumsum(np.full(robots - 1, delta, _F32), dtype=_F32)])
    t64 = theta.astype(float)
    x = (float(radius) * np.sin(t64)).astype(_F32).astype(float)
    y = (float(radius) * np.cos(t64)).astype(_F32).astype(float)
    direction = (t64 - _QUARTER).astype(_F32).astype(float)
    return np.column_stack([x, y, kilombo_heading(direction)])


def _line(robots: int, spacing: int, reverse: bool) -> np.ndarray:
    """``distribute_line`` (60 mm apart) and ``distribute_rline`` (50 mm, reversed), heading
    Kilombo's default (compass pi/2: along +x)."""
    index = np.arange(robots)
    x = spacing * (robots - index if reverse else index) - 40 * (robots - 1)
    return np.column_stack([x.astype(float), np.zeros(robots), kilombo_heading(np.full(robots, math.pi / 2))])  # fmt: skip


def kilombo_poses(kind: str, robots: int, seed: int, box: tuple[int, int] = (100, 100)) -> np.ndarray:  # fmt: skip
    """Kilombo's start poses (robots, 3) of formation ``kind`` after ``srand(seed)``, in our
    axes: x_mm, y_mm, theta_rad."""
    if kind == "random":
        return _random(robots, seed, box)
    if kind == "line":
        return _line(robots, 60, reverse=False)
    if kind == "rline":
        return _line(robots, 50, reverse=True)
    if kind == "pile":
        return _rings(robots, 1.3 * KILOMBO_RADIUS_MM, 1.0, None)
    if kind == "random_pile":
        return _rings(robots, 1.3 * KILOMBO_RADIUS_MM, 1.0, _random_directions(robots, seed))
    if kind == "ellipse":
        return _rings(robots, 1.5 * KILOMBO_RADIUS_MM, 0.75, None)
    if kind == "circle":
        return _circle(robots)
    raise ValueError(f"not a Kilombo formation: {kind!r} (choose from {', '.join(KILOMBO_FORMATIONS)})")  # fmt: skip

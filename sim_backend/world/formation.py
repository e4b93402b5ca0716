"""Initial poses: uniform random without overlap, grid, line, pile, circle, Kilombo's
placements (``sim_backend.world.kilombo_formation``), or explicit poses.

Poses are (robots, 3) arrays of x_mm, y_mm, theta_rad for one run, drawn from that run's
set-up generator; headings are uniform random.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from sim_backend.world.config import ArenaConfig, FormationConfig
from sim_backend.world.contacts import max_overlap, resolve_contacts
from sim_backend.world.errors import FormationError
from sim_backend.world.grid import GridShape, build_grid, row_span, start_entries
from sim_backend.world.kilombo_formation import kilombo_poses
from sim_backend.world.obstacles import overlapping

MAX_REDRAWS = 2000


@numba.njit(cache=True, error_model="numpy")
def _overlaps_earlier(x, y, diameter, half_w, half_h, cell, cols, rows, cell_of, start, order, out):
    """Mark robots that overlap a robot of lower index (grid search)."""
    build_grid(x, y, half_w, half_h, cell, cols, rows, cell_of, start, order)
    d2 = diameter * diameter
    any_hit = False
    for i in range(x.size):
        out[i] = False
        c = cell_of[i]
        cx, cy = c % cols, c // cols
        for ny in range(max(cy - 1, 0), min(cy + 2, rows)):
            first, end = row_span(start, cols, ny, cx)
            for k in range(first, end):
                j = order[k]
                if j < i and (x[i] - x[j]) ** 2 + (y[i] - y[j]) ** 2 < d2:
                    out[i] = True
                    any_hit = True
    return any_hit


def random_positions(
    rng: np.random.Generator, robots: int, arena: ArenaConfig, diameter: float
) -> np.ndarray:
    """Uniform random centres inside the walls with no two bodies overlapping and none on an
    obstacle (rejection)."""
    half_w, half_h = arena.width_mm / 2 - diameter / 2, arena.height_mm / 2 - diameter / 2
    if half_w <= 0 or half_h <= 0:
        raise FormationError(
            f"the arena ({arena.width_mm} x {arena.height_mm} mm) is smaller than a robot"
        )
    shape = GridShape.for_arena(arena.width_mm, arena.height_mm, diameter)
    x = rng.uniform(-half_w, half_w, robots)
    y = rng.uniform(-half_h, half_h, robots)
    cell_of = np.empty(robots, np.int64)
    start = np.empty(start_entries(shape.cols * shape.rows), np.int64)
    order = np.empty(robots, np.int64)
    hit = np.empty(robots, np.bool_)
    for _ in range(MAX_REDRAWS):
        args = (
            diameter,
            arena.width_mm / 2,
            arena.height_mm / 2,
            shape.cell_mm,
            shape.cols,
            shape.rows,
        )
        crowded = _overlaps_earlier(x, y, *args, cell_of, start, order, hit)
        if arena.obstacles:
            hit |= overlapping(x, y, diameter / 2, arena.obstacles)
        if not crowded and not hit.any():
            return np.column_stack([x, y])
        count = int(hit.sum())
        x[hit] = rng.uniform(-half_w, half_w, count)
        y[hit] = rng.uniform(-half_h, half_h, count)
    raise FormationError(
        f"cannot place {robots} robots of {diameter} mm without overlap in a "
        f"{arena.width_mm} x {arena.height_mm} mm arena"
    )


def lattice_positions(robots: int, spacing: float) -> np.ndarray:
    """A square lattice centred at the origin, filled row by row."""
    cols = math.ceil(math.sqrt(robots))
    index = np.arange(robots)
    rows = math.ceil(robots / cols)
    return np.column_stack(
        [(index % cols - (cols - 1) / 2) * spacing, ((rows - 1) / 2 - index // cols) * spacing]
    )


def pile_positions(
    rng: np.random.Generator, robots: int, arena: ArenaConfig, diameter: float
) -> np.ndarray:
    """A dense heap at the centre: random points in a small disc pushed apart until none overlap."""
    radius = diameter * math.sqrt(robots) * 0.55
    angle = rng.uniform(0, 2 * math.pi, robots)
    dist = radius * np.sqrt(rng.uniform(0, 1, robots))
    xy = np.column_stack([dist * np.cos(angle), dist * np.sin(angle)])
    return settle_positions(xy, arena, diameter, f"a pile of {robots} robots")


def settle_positions(
    xy: np.ndarray, arena: ArenaConfig, diameter: float, what: str = "the robots"
) -> np.ndarray:
    """Centres (robots, 2) pushed inside the walls and apart until no two bodies overlap, each
    moved as little as contacts move it (poses measured by a camera overlap by its error)."""
    xy = np.asarray(xy, dtype=float)
    x, y = xy[:, 0].copy(), xy[:, 1].copy()
    robots = x.size
    moving = np.ones(robots, np.int8)
    shape = GridShape.for_arena(arena.width_mm, arena.height_mm, diameter * 1.5)
    cell_of = np.empty(robots, np.int64)
    start = np.empty(start_entries(shape.cols * shape.rows), np.int64)
    order = np.empty(robots, np.int64)
    half_w, half_h = arena.width_mm / 2, arena.height_mm / 2
    for _ in range(500):
        build_grid(x, y, half_w, half_h, shape.cell_mm, shape.cols, shape.rows, cell_of, start, order)  # fmt: skip
        resolve_contacts(
            x, y, moving, diameter, 1.0, half_w, half_h, 4, True, shape.cols, shape.rows,
            cell_of, start, order,
        )  # fmt: skip
        if max_overlap(x, y, diameter) <= 1e-6:
            return np.column_stack([x, y])
    raise FormationError(f"cannot settle {what} in the arena without overlap")


def initial_poses(
    rng: np.random.Generator,
    robots: int,
    arena: ArenaConfig,
    formation: FormationConfig,
    diameter: float,
    *,
    kilombo_seed: int = 0,
    walls: bool = True,
) -> np.ndarray:
    """One run's starting poses (robots, 3): x_mm, y_mm, theta_rad. Kilombo's placements
    are drawn after ``srand(kilombo_seed)`` and may overlap; explicit poses are the same
    in every run; both are refused outside the walls only when the world has walls."""
    kind = formation.kind
    if kind == "poses" or formation.placement == "kilombo":
        if kind == "poses":
            poses = np.array(formation.poses, dtype=float).reshape(robots, 3)
        else:
            poses = kilombo_poses(kind, robots, kilombo_seed, formation.box_mm)
        if walls:
            check_inside(poses, arena, diameter, f"formation {kind!r}")
        return poses
    if kind == "random":
        xy = random_positions(rng, robots, arena, diameter)
    elif kind == "pile":
        xy = pile_positions(rng, robots, arena, diameter)
    elif kind == "grid":
        xy = lattice_positions(robots, max(formation.spacing_mm, diameter))
    elif kind == "line":
        spacing = max(formation.spacing_mm, diameter)
        xy = np.column_stack([(np.arange(robots) - (robots - 1) / 2) * spacing, np.zeros(robots)])
    else:
        ring = formation.radius_mm or max(diameter * robots / (2 * math.pi) * 1.2, diameter)
        angle = np.arange(robots) * 2 * math.pi / robots
        xy = np.column_stack([ring * np.cos(angle), ring * np.sin(angle)])
    theta = rng.uniform(-math.pi, math.pi, robots)
    poses = np.column_stack([xy, theta])
    check_poses(poses, arena, diameter, f"formation {kind!r}")
    return poses


def check_inside(poses: np.ndarray, arena: ArenaConfig, diameter: float, what: str) -> None:
    """Refuse poses whose body crosses a wall or overlaps an obstacle."""
    r = diameter / 2
    blocked = overlapping(poses[:, 0], poses[:, 1], r, arena.obstacles)
    if blocked.any():
        i = int(np.flatnonzero(blocked)[0])
        raise FormationError(
            f"{what}: robot {i} at ({poses[i, 0]:.1f}, {poses[i, 1]:.1f}) mm overlaps an obstacle"
        )
    outside = (np.abs(poses[:, 0]) > arena.width_mm / 2 - r + 1e-9) | (
        np.abs(poses[:, 1]) > arena.height_mm / 2 - r + 1e-9
    )
    if outside.any():
        i = int(np.flatnonzero(outside)[0])
        raise FormationError(
            f"{what}: robot {i} at ({poses[i, 0]:.1f}, {poses[i, 1]:.1f}) mm is outside the walls"
        )


def check_poses(poses: np.ndarray, arena: ArenaConfig, diameter: float, what: str) -> None:
    """Refuse poses outside the walls or with overlapping bodies."""
    poses = np.asarray(poses, dtype=float)
    if poses.ndim != 2 or poses.shape[1] != 3:
        raise FormationError(f"{what}: poses must be shaped (robots, 3), got {poses.shape}")
    check_inside(poses, arena, diameter, what)
    if poses.shape[0] > 1 and max_overlap(poses[:, 0].copy(), poses[:, 1].copy(), diameter) > 1e-6:
        raise FormationError(f"{what}: robot bodies overlap (centres closer than {diameter} mm)")

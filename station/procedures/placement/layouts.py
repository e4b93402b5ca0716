"""Where ``place`` puts the robots: targets from a layout, checked against the arena.

Layouts (``LAYOUTS``): ``grid`` (a square lattice at the arena's centre, ``spacing_mm``
apart), ``line`` (along x through the centre), ``circle`` (a ring at the centre, neighbours
``spacing_mm`` apart along it), ``clear-corners`` (every robot stays where it is but those on
or near a corner tag, which move just clear of it) and ``poses`` (explicit targets by uid
from a CSV or TOML file of uid, x_mm, y_mm and optionally theta_deg). Every target lies
inside the walls, clear of the corner tags (vision_tracker.layout) with a margin, and no two
closer than a body (33 mm) plus the margin; a layout that cannot hold its robots is one
``StationError`` line.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ohc_protocol.files import read_text_file, validate_file
from sim_backend.world.config import BODY_DIAMETER_MM
from sim_backend.world.formation import lattice_positions
from station.errors import StationError
from vision_tracker.layout import (
    ARENA_HEIGHT_MM,
    ARENA_WIDTH_MM,
    CORNER_TAG_SIZE_MM,
    corner_tag_centres,
)

LAYOUTS = ("grid", "line", "circle", "clear-corners", "poses")
MARGIN_MM = 10.0  # clearance beyond a body: from the walls, the corner tags and each other
DEFAULT_SPACING_MM = 100.0
CLEAR_MARGIN_MM = 25.0  # a robot cleared off a corner tag keeps this much: the margin plus
# what a placement tolerance may leave it off its target


@dataclass(frozen=True)
class Arena:
    """The arena the robots are placed in: its size (centred at the origin) and corner tags."""

    width_mm: float = ARENA_WIDTH_MM
    height_mm: float = ARENA_HEIGHT_MM
    corner_tag_size_mm: float = CORNER_TAG_SIZE_MM

    @property
    def corner_tags(self) -> np.ndarray:
        """(4, 2) the corner tags' centres."""
        return np.array(list(corner_tag_centres(self.width_mm, self.height_mm).values()))

    def near_corner(self, xy: np.ndarray, margin_mm: float = MARGIN_MM) -> np.ndarray:
        """(n,) bool: a body at ``xy`` (n, 2) would come within ``margin_mm`` of a corner tag."""
        reach = self.corner_tag_size_mm / 2 + BODY_DIAMETER_MM / 2 + margin_mm
        gap = np.abs(np.asarray(xy, float)[:, None, :] - self.corner_tags[None, :, :]).max(-1)
        return (gap < reach).any(axis=1)

    def inside(self, xy: np.ndarray, margin_mm: float = MARGIN_MM) -> np.ndarray:
        """(n,) bool: a body at ``xy`` keeps ``margin_mm`` from the walls."""
        xy = np.asarray(xy, float)
        r = BODY_DIAMETER_MM / 2 + margin_mm
        return (np.abs(xy[:, 0]) <= self.width_mm / 2 - r) & (
            np.abs(xy[:, 1]) <= self.height_mm / 2 - r
        )


@dataclass(frozen=True)
class Targets:
    """Where robots go: (n, 2) positions and (n,) headings in rad (NaN: any heading); ``uids``
    names the robot of each target (explicit poses), or is None (assign the nearest)."""

    xy: np.ndarray
    theta_rad: np.ndarray
    uids: tuple[int, ...] | None = None


def layout_targets(
    layout: str, robots: int, arena: Arena, spacing_mm: float = DEFAULT_SPACING_MM
) -> Targets:
    """The targets of a shape layout (grid, line, circle) for ``robots`` robots, checked."""
    spacing = float(spacing_mm)
    if layout == "grid":
        xy = lattice_positions(robots, spacing)
    elif layout == "line":
        xy = np.column_stack([(np.arange(robots) - (robots - 1) / 2) * spacing, np.zeros(robots)])
    elif layout == "circle":
        radius = robots * spacing / (2 * math.pi) if robots > 1 else 0.0
        angle = np.arange(robots) * 2 * math.pi / robots
        xy = np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
    else:
        raise StationError(f"unknown layout {layout!r}; choose from {', '.join(LAYOUTS)}")
    targets = Targets(xy, np.full(robots, np.nan))
    check_targets(targets, arena, f"layout {layout} ({robots} robots, {spacing:g} mm apart)")
    return targets


def check_targets(targets: Targets, arena: Arena, what: str) -> None:
    """Refuse targets outside the walls, on a corner tag or closer than a body plus margin."""
    xy = targets.xy
    name = (lambda i: f"uid {targets.uids[i]}") if targets.uids else (lambda i: f"target {i}")
    out = np.flatnonzero(~arena.inside(xy))
    if out.size:
        i = int(out[0])
        raise StationError(
            f"{what}: {name(i)} at ({xy[i, 0]:.0f}, {xy[i, 1]:.0f}) mm is outside the arena "
            f"({arena.width_mm:g} x {arena.height_mm:g} mm, {MARGIN_MM:g} mm from the walls)"
        )
    corner = np.flatnonzero(arena.near_corner(xy))
    if corner.size:
        i = int(corner[0])
        raise StationError(
            f"{what}: {name(i)} at ({xy[i, 0]:.0f}, {xy[i, 1]:.0f}) mm is on or near a corner tag"
        )
    if len(xy) > 1:
        gap = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
        gap[np.diag_indices(len(xy))] = np.inf
        i, j = np.unravel_index(int(np.argmin(gap)), gap.shape)
        if gap[i, j] < BODY_DIAMETER_MM + MARGIN_MM:
            raise StationError(
                f"{what}: {name(i)} and {name(j)} are {gap[i, j]:.0f} mm apart, closer than a "
                f"body ({BODY_DIAMETER_MM:g} mm) plus {MARGIN_MM:g} mm"
            )


def clear_corner_targets(xy: np.ndarray, arena: Arena) -> np.ndarray:
    """Targets that keep every robot (``xy`` (n, 2), NaN: not seen) where it is but those on
    or near a corner tag: each of those goes to the nearest free spot clear of it, towards
    the arena's centre."""
    xy = np.asarray(xy, float)
    targets = xy.copy()
    seen = np.isfinite(xy).all(axis=1)
    for i in np.flatnonzero(seen & arena.near_corner(np.nan_to_num(xy))):
        targets[i] = _free_spot(xy[i], np.delete(targets, i, axis=0), arena)
    return targets


def _free_spot(start: np.ndarray, others: np.ndarray, arena: Arena) -> np.ndarray:
    """The nearest point to ``start`` that is inside, clear of the corners and of ``others``."""
    others = others[np.isfinite(others).all(axis=1)]
    heading = math.atan2(-start[1], -start[0])  # towards the centre first
    for distance in np.arange(5.0, 400.0, 5.0):
        for turn in np.radians([0, 20, -20, 40, -40, 60, -60, 80, -80]):
            spot = start + distance * np.array([math.cos(heading + turn), math.sin(heading + turn)])
            point = spot[None, :]
            clear = not len(others) or np.hypot(*(others - spot).T).min() >= (
                BODY_DIAMETER_MM + MARGIN_MM
            )
            off_corner = not arena.near_corner(point, CLEAR_MARGIN_MM)[0]
            if arena.inside(point)[0] and off_corner and clear:
                return spot
    raise StationError(
        f"clear-corners: no free spot near ({start[0]:.0f}, {start[1]:.0f}) mm clear of the "
        "corner tags and the other robots"
    )


class _PoseRow(BaseModel):
    """One explicit target: a robot's uid, position (mm) and optional heading (degrees)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    uid: int = Field(ge=0, le=0xFFFE)
    x_mm: float
    y_mm: float
    theta_deg: float | None = None


class _PosesFile(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    robot: list[_PoseRow] = Field(min_length=1)


def load_poses(path: Path, arena: Arena) -> Targets:
    """Explicit targets from a CSV (header uid,x_mm,y_mm[,theta_deg]) or TOML file
    (``[[robot]]`` tables with those keys), checked; each fault one line naming the file."""
    path = Path(path)
    what = "poses file"
    if path.suffix.lower() == ".toml":
        from ohc_protocol.files import load_toml_file

        data = load_toml_file(path, what=what, error=StationError)
    else:
        data = {"robot": _csv_rows(read_text_file(path, what=what, error=StationError), path)}
    rows = validate_file(_PosesFile, data, path, what=what, error=StationError).robot
    uids = [row.uid for row in rows]
    repeated = sorted({u for u in uids if uids.count(u) > 1})
    if repeated:
        raise StationError(f"{what} {path}: uid {repeated[0]} is given more than once")
    xy = np.array([[row.x_mm, row.y_mm] for row in rows])
    theta = np.array(
        [np.nan if row.theta_deg is None else math.radians(row.theta_deg) for row in rows]
    )
    targets = Targets(xy, theta, tuple(uids))
    check_targets(targets, arena, f"{what} {path}")
    return targets


def _csv_rows(text: str, path: Path) -> list[dict[str, str]]:
    """The rows of a poses CSV as dicts (empty cells left out); a bad header is named."""
    reader = csv.DictReader(io.StringIO(text))
    header = [name.strip() for name in reader.fieldnames or []]
    needed = {"uid", "x_mm", "y_mm"}
    if not needed <= set(header) or not set(header) <= needed | {"theta_deg"}:
        raise StationError(
            f"poses file {path}: the header must be uid,x_mm,y_mm[,theta_deg], got "
            f"{','.join(header) or 'nothing'}"
        )
    rows = []
    for row in reader:
        cells = {key.strip(): (value or "").strip() for key, value in row.items() if key}
        if None in row:
            raise StationError(f"poses file {path}: line {reader.line_num}: too many cells")
        rows.append({key: value for key, value in cells.items() if value})
    return rows

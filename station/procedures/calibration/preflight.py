"""What a calibration checks before it measures, so that it fails loudly instead of measuring
nothing: the camera tracks enough frames per lab second for the measuring windows (else the
time scale that would work on this machine), the robots stand clear of the corner tags and
of each other, and which robots run the procedure's program (they answer an addressed
motion the camera sees).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

import numpy as np

from calibration.columns import column_median
from calibration.errors import MeasurementError
from ohc_protocol.calibration_program import CALIBRATION_TYPE, Drive
from ohc_protocol.kilolib import TICKS_PER_SECOND
from station.backend import Backend
from station.procedures.calibration import tracks as tr
from vision_tracker.layout import corner_tag_centres
from vision_tracker.tracker import wrap_angle

WINDOW_FRAMES = tr.MIN_SAMPLES + 1  # tracked frames a measuring window needs (one to spare)
FRAME_LOOK_S = 2.0  # lab seconds the camera is watched to count its tracked frames
ROBOT_RADIUS_MM = 16.5
TAG_CLEARANCE_MM = 10.0  # between a robot's body and a corner tag's edge
RUNNING_DRIVE_S = 1.5  # lab seconds of the addressed drive that shows a robot runs the program
RUNNING_MOVED_MM = 6.0  # how far it must move in it ...
RUNNING_TURNED_DEG = 15.0  # ... or turn
PLACE_HINT = "kilostation place will place them"


class NotReady(MeasurementError):
    """The lab is not ready to be measured (too few frames, robots badly placed)."""


# ----- frames --------------------------------------------------------------------------
def tracked_frames(tracks: tr.Tracks) -> int:
    """Frames in which the camera saw at least one of the robots."""
    return int(tracks.seen.any(axis=1).sum()) if tracks.t_s.size else 0


def frames_needed_per_lab_s(window_s: float) -> float:
    """Tracked frames per lab second that give a ``window_s`` window WINDOW_FRAMES."""
    return WINDOW_FRAMES / window_s


def frame_rate_problem(rate: float, window_s: float, scale: float | None) -> str | None:
    """One line saying that ``rate`` tracked frames per lab s are too few for windows of
    ``window_s`` lab s and which time scale would give enough (frames per wall second stay
    about the same on a machine: the rate times the scale); None when they are enough."""
    need = frames_needed_per_lab_s(window_s)
    if rate >= need:
        return None
    got = f"only {rate:.1f} tracked frames per lab s"
    wants = f"the windows ({window_s:g} lab s measured) need {need:.1f}"
    if scale is None or rate * scale <= 0:
        return f"{got}; {wants}: is the camera seeing the robots?"
    works = rate * scale / need
    if works >= 1:
        suggestion = f"use --time-scale {math.floor(works):d} or lower"
    elif works >= 0.1:
        suggestion = f"use --time-scale {math.floor(works * 10) / 10:g} or lower"
    else:
        suggestion = "is the camera seeing the robots?"
    return f"{got} at --time-scale {scale:g}; {wants}: {suggestion}"


def clock_scale(backend: Backend) -> float | None:
    """Lab seconds per wall second of the backend's clock (None: not a paced clock)."""
    scale = getattr(backend.clock, "scale", None)
    return float(scale) if isinstance(scale, int | float) else None


def check_frame_rate(
    backend: Backend, uids: Iterable[int], window_s: float, look_s: float = FRAME_LOOK_S
) -> float:
    """Watch every camera frame for ``look_s`` lab s and refuse (NotReady) when the tracked
    frames per lab s are too few for windows of ``window_s``; returns the rate."""
    ids = np.array(sorted(uids), dtype=np.int64)
    look = tr.tracks_from_batches(backend.observe(look_s), ids)
    rate = tracked_frames(look) / look_s
    problem = frame_rate_problem(rate, window_s, clock_scale(backend))
    if problem is not None:
        raise NotReady(problem)
    return rate


def check_window(backend: Backend, tracks: tr.Tracks, window_s: float, name: str) -> None:
    """Refuse (NotReady) a measuring window ``name`` of ``window_s`` lab s that holds fewer
    than WINDOW_FRAMES tracked frames, naming the time scale that would work."""
    frames = tracked_frames(tracks)
    if frames >= WINDOW_FRAMES:
        return
    rate = frames / window_s
    problem = frame_rate_problem(rate, window_s, clock_scale(backend))
    raise NotReady(f"{name}: {frames} tracked frames in the window, {problem}")


# ----- placement -----------------------------------------------------------------------
def corner_tags_of(
    backend: Backend, arena_mm: tuple[float, float] | None
) -> tuple[dict[int, tuple[float, float]], float] | None:
    """The corner tags (id -> centre mm) and their side (mm): the backend's arena
    calibration, else the standard layout on an arena of ``arena_mm``; None if unknown."""
    calibration = getattr(backend, "calibration", None)
    layout = getattr(calibration, "layout", None)
    if layout is not None:
        return dict(layout.corner_tags), float(layout.corner_tag_size_mm)
    if arena_mm is not None:
        from vision_tracker.layout import CORNER_TAG_SIZE_MM

        return corner_tag_centres(*arena_mm), CORNER_TAG_SIZE_MM
    return None


def placement_problems(
    uids: np.ndarray,
    x_mm: np.ndarray,
    y_mm: np.ndarray,
    spacing_mm: float,
    corners: tuple[dict[int, tuple[float, float]], float] | None,
) -> list[str]:
    """One line per robot that covers a corner tag's surroundings or stands closer than
    ``spacing_mm`` (centre to centre) to another robot; robots not seen are left out."""
    seen = np.isfinite(x_mm) & np.isfinite(y_mm)
    problems = []
    if corners is not None:
        centres, side = corners
        reach = side / 2 + ROBOT_RADIUS_MM + TAG_CLEARANCE_MM
        for tag, (cx, cy) in sorted(centres.items()):
            with np.errstate(invalid="ignore"):
                near = seen & (np.abs(x_mm - cx) < reach) & (np.abs(y_mm - cy) < reach)
            problems += [f"robot {uid} covers corner tag {tag}" for uid in uids[near].tolist()]
    dx = x_mm[:, None] - x_mm[None, :]
    dy = y_mm[:, None] - y_mm[None, :]
    distance = np.nan_to_num(np.hypot(dx, dy), nan=np.inf)
    np.fill_diagonal(distance, np.inf)
    for row in np.flatnonzero(seen & (distance.min(axis=1) < spacing_mm)):
        other = int(np.argmin(distance[row]))
        problems.append(
            f"robot {uids[row]} is {distance[row, other]:.0f} mm from robot {uids[other]}"
        )
    return problems


def check_placement(
    backend: Backend,
    uids: np.ndarray,
    x_mm: np.ndarray,
    y_mm: np.ndarray,
    spacing_mm: float,
    arena_mm: tuple[float, float] | None,
) -> None:
    """Refuse (NotReady, one line) robots on a corner tag or closer than ``spacing_mm``."""
    problems = placement_problems(uids, x_mm, y_mm, spacing_mm, corner_tags_of(backend, arena_mm))
    if problems:
        raise NotReady(
            f"robots must stand clear of the corner tags and {spacing_mm:g} mm apart: "
            f"{'; '.join(problems)} (move them; {PLACE_HINT})"
        )


# ----- running the program ---------------------------------------------------------------
def robots_running(
    backend: Backend,
    uids: Iterable[int],
    *,
    value: int,
    command_s: float,
    next_sequence: Callable[[], int],
    drive_s: float = RUNNING_DRIVE_S,
) -> set[int]:
    """Which of ``uids`` run the calibration program: each is sent an addressed drive (both
    motors at ``value`` for ``drive_s``) and the camera must see it move or turn (a robot
    with one weak motor pivots instead)."""
    ids = np.array(sorted(uids), dtype=np.int64)
    if ids.size == 0:
        return set()
    x0, y0, theta0 = _pose(backend, ids)
    ticks = round(drive_s * TICKS_PER_SECOND)
    for uid in ids.tolist():
        command = Drive(uid, next_sequence(), value, value, ticks)
        backend.send_message(CALIBRATION_TYPE, command.to_message().data, command_s)
    for _ in backend.observe(drive_s + 0.3, every_s=0.2):  # watched, so the tracker follows
        pass
    x1, y1, theta1 = _pose(backend, ids)
    with np.errstate(invalid="ignore"):
        moved = np.hypot(x1 - x0, y1 - y0) >= RUNNING_MOVED_MM
        turned = np.abs(np.degrees(wrap_angle(theta1 - theta0))) >= RUNNING_TURNED_DEG
    return set(ids[moved | turned].tolist())


def _pose(backend: Backend, ids: np.ndarray):
    """Each robot's median position and mean heading over half a lab second (NaN: unseen)."""
    look = tr.record(backend, 0.5, 0.1, ids)
    return column_median(look.x_mm), column_median(look.y_mm), tr.mean_heading(look)


def check_windows(backend: Backend, tracks: tr.Tracks, window_s: float, name: str) -> None:
    """Refuse (NotReady) a long recording any ``window_s`` stretch of which holds fewer than
    WINDOW_FRAMES tracked frames, naming the stretch and the time scale that would work."""
    if tracks.t_s.size == 0:
        check_window(backend, tracks, window_s, name)
        return
    seen = tracks.seen.any(axis=1)
    start = float(tracks.t_s[0])
    edges = np.arange(start, float(tracks.t_s[-1]) - window_s / 2, window_s)
    counts = np.histogram(tracks.t_s[seen], np.append(edges, edges[-1] + window_s))[0]
    worst = int(np.argmin(counts))
    if counts[worst] >= WINDOW_FRAMES:
        return
    problem = frame_rate_problem(counts[worst] / window_s, window_s, clock_scale(backend))
    raise NotReady(
        f"{name}: {counts[worst]} tracked frames in the {window_s:g} lab s from "
        f"{edges[worst] - start:.0f} lab s in, {problem}"
    )


# ----- a listener's neighbours ------------------------------------------------------------
TABLE_MM = (33.0, 100.0)  # the distances a listener's IR tables cover
SWING_MM = 2 * ROBOT_RADIUS_MM  # how far the survey's pivots move a neighbour (a body's width)
TABLE_STEP_MM = 5.0  # the tables' entries lie every this many mm from 33 on


def neighbour_problem(
    listener: int, uids: np.ndarray, x_mm: np.ndarray, y_mm: np.ndarray
) -> str | None:
    """One line when the listener's neighbours, as they stand, cannot spread over the
    tables' 33..100 mm (every entry within SWING_MM of a neighbour's distance, two
    neighbours at least); None when they can (or the listener is not seen)."""
    me = np.flatnonzero(uids == listener)
    if me.size == 0 or not (np.isfinite(x_mm[me[0]]) and np.isfinite(y_mm[me[0]])):
        return None
    others = (uids != listener) & np.isfinite(x_mm) & np.isfinite(y_mm)
    d = np.hypot(x_mm[others] - x_mm[me[0]], y_mm[others] - y_mm[me[0]])
    near = d <= TABLE_MM[1] + SWING_MM
    entries = np.arange(TABLE_MM[0], TABLE_MM[1], TABLE_STEP_MM)
    covered = (np.abs(entries[:, None] - d[near][None, :]) <= SWING_MM).any(axis=1)
    if near.sum() >= 2 and covered.all():
        return None
    nearest = sorted(zip(uids[others].tolist(), d.tolist(), strict=True), key=lambda p: p[1])
    where = ", ".join(f"robot {u} {v:.0f} mm" for u, v in nearest[:6])
    lacking = entries[~covered]
    gap = f"; none near {lacking.min():.0f}..{lacking.max():.0f} mm" if lacking.size else ""
    return (
        f"robot {listener}'s neighbours must spread over {TABLE_MM[0]:g} to {TABLE_MM[1]:g} mm "
        f"(two at least, each table distance within {SWING_MM:g} mm of one): seen at "
        f"{where or 'none'}{gap} (place robots around it; {PLACE_HINT})"
    )


def check_neighbours(backend: Backend, listener: int, uids: Iterable[int]) -> None:
    """Refuse (NotReady) a survey whose listener's neighbours cannot spread over the tables."""
    ids = np.array(sorted(uids), dtype=np.int64)
    x, y, _ = _pose(backend, ids)
    problem = neighbour_problem(listener, ids, x, y)
    if problem is not None:
        raise NotReady(problem)

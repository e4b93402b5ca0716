"""What the camera measured of each robot's motion: straight speed and pivot rates.

Each trajectory is cut into segments from its speed and heading rate, both estimated over a
centred window of ``rate_window_s``: a sample is *straight* when the robot moves at least
``straight_min_mm_s`` while turning at most ``straight_max_deg_s``, a *left* or *right pivot*
when it turns at least ``pivot_min_deg_s`` counter-clockwise or clockwise (a Kilobot pivots
about a rear leg, so its centre moves too), and *other* otherwise (still, unknown). Only free
motion is measured: a sample where the robot's centre is within ``contact_mm`` of another
known robot's or within ``wall_mm`` of the arena's wall is *other* too (a pushed or blocked
robot moves unlike its motors).
A segment is a run of equal labels; it is trimmed by half a window at both ends (where the
window mixed two motions) and measured only if at least ``min_segment_s`` remain: its speed
is the net displacement over its duration (mm/s), its pivot rate the net heading change
over its duration (deg/s). A robot's figure is the median over its segments (pooled over
runs for simulated runs). Left and right pivots are measured apart: a robot's two motors
differ, and so do its two pivot rates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from station.procedures.matching.align import UNKNOWN_STATE, Aligned, Track
from station.procedures.matching.context import MatchSettings
from station.procedures.matching.stats import group_medians

OTHER, STRAIGHT, LEFT, RIGHT = 0, 1, 2, 3
KINDS = (STRAIGHT, LEFT, RIGHT)


@dataclass(frozen=True)
class Segments:
    """Measured segments, one entry each: run and robot index, label, duration (s) and rate
    (mm/s for straight segments, deg/s for pivots)."""

    robot: np.ndarray
    run: np.ndarray
    label: np.ndarray
    duration_s: np.ndarray
    rate: np.ndarray


@dataclass(frozen=True)
class Measured:
    """One motion per robot (robots,): the real run's median rate and segment count, the
    model's rate, the relative error (measured - assumed) / assumed, and the same
    measurement on simulated runs (the method's own bias)."""

    rate: np.ndarray  # NaN: no segment
    segments: np.ndarray
    assumed: np.ndarray
    error: np.ndarray
    sim_rate: np.ndarray


@dataclass(frozen=True)
class RobotMotion:
    """Per robot: straight speed (mm/s), left and right pivot rates (deg/s), against the model."""

    uid: np.ndarray
    straight: Measured
    left: Measured
    right: Measured
    sim_segments: np.ndarray  # segments measured per simulated run (all kinds), median
    moved_mm: np.ndarray  # the real robot's farthest distance from where it was first seen
    sim_moved_mm: np.ndarray  # the same of its simulated copies (median over runs)
    sim_least_moved_mm: np.ndarray  # the least of its copies' in every simulated run
    sim_copies: int  # the simulated runs behind sim_least_moved_mm

    @property
    def segments(self) -> np.ndarray:
        """The real run's measured segments of every kind, per robot."""
        return self.straight.segments + self.left.segments + self.right.segments


def half_window(step_s: float, window_s: float) -> int:
    """Samples on each side of the rate window (at least one)."""
    return max(1, int(round(0.5 * window_s / step_s)))


def wrap(angle: np.ndarray) -> np.ndarray:
    """Angles (rad) wrapped into [-pi, pi)."""
    return (angle + np.pi) % (2 * np.pi) - np.pi


def rates(t_s: np.ndarray, track: Track, half: int) -> tuple[np.ndarray, np.ndarray]:
    """Speed (mm/s) and signed heading rate (deg/s) over a centred window, (runs, samples,
    robots); NaN within ``half`` samples of the ends or next to an unknown pose."""
    shape = track.x_mm.shape
    speed, turn = np.full(shape, np.nan), np.full(shape, np.nan)
    if shape[1] <= 2 * half:
        return speed, turn
    span = (t_s[2 * half :] - t_s[: -2 * half])[None, :, None]
    dx = track.x_mm[:, 2 * half :] - track.x_mm[:, : -2 * half]
    dy = track.y_mm[:, 2 * half :] - track.y_mm[:, : -2 * half]
    dth = wrap(track.theta_rad[:, 2 * half :] - track.theta_rad[:, : -2 * half])
    speed[:, half:-half] = np.hypot(dx, dy) / span
    turn[:, half:-half] = np.degrees(dth) / span
    return speed, turn


def labels(speed: np.ndarray, turn: np.ndarray, settings: MatchSettings) -> np.ndarray:
    """STRAIGHT, LEFT, RIGHT or OTHER per sample (int8); OTHER where the rates are unknown."""
    out = np.full(speed.shape, OTHER, dtype=np.int8)
    rate = np.abs(turn)
    out[(speed >= settings.straight_min_mm_s) & (rate <= settings.straight_max_deg_s)] = STRAIGHT
    out[turn >= settings.pivot_min_deg_s] = LEFT
    out[turn <= -settings.pivot_min_deg_s] = RIGHT
    return out


def near_another(track: Track, distance_mm: float) -> np.ndarray:
    """Where a robot's centre is within ``distance_mm`` of another known robot's, (runs,
    samples, robots); computed in float32 chunks of (run, sample) rows."""
    x = track.x_mm.reshape(-1, track.x_mm.shape[-1]).astype(np.float32)
    y = track.y_mm.reshape(x.shape).astype(np.float32)
    robots = x.shape[1]
    out = np.zeros(x.shape, dtype=bool)
    limit = np.float32(distance_mm) ** 2
    chunk = max(1, NEIGHBOUR_CHUNK // max(1, robots * robots))
    for begin in range(0, len(x), chunk):  # chunks of rows, each vectorised over all robots
        rows = slice(begin, begin + chunk)
        dx = x[rows, :, None] - x[rows, None, :]
        dy = y[rows, :, None] - y[rows, None, :]
        close = dx * dx + dy * dy < limit  # NaN (unknown) compares False
        close[:, np.arange(robots), np.arange(robots)] = False
        out[rows] = close.any(axis=2)
    return out.reshape(track.x_mm.shape)


NEIGHBOUR_CHUNK = 4_000_000
"""Pair distances computed at once by ``near_another``."""


def in_contact(
    track: Track, settings: MatchSettings, arena_mm: tuple[float, float] | None
) -> np.ndarray:
    """Where a robot may touch another robot or the wall of an arena centred at the origin
    (``arena_mm``: width, height; None: no wall), (runs, samples, robots)."""
    touching = near_another(track, settings.contact_mm)
    if arena_mm is not None:
        width, height = arena_mm
        margin = np.fmin(0.5 * width - np.abs(track.x_mm), 0.5 * height - np.abs(track.y_mm))
        touching |= margin < settings.wall_mm  # NaN (unknown) compares False
    return touching


def segments(
    t_s: np.ndarray,
    track: Track,
    settings: MatchSettings,
    step_s: float,
    arena_mm: tuple[float, float] | None = None,
) -> Segments:
    """Every measured straight and pivot segment of every run and robot, in free motion only
    (away from other robots and from the wall of ``arena_mm``, when given)."""
    half = half_window(step_s, settings.rate_window_s)
    speed, turn = rates(t_s, track, half)
    runs, samples, robots = speed.shape
    found = labels(speed, turn, settings)
    found[in_contact(track, settings, arena_mm)] = OTHER
    flat = np.moveaxis(found, 1, -1).reshape(-1)  # run, robot, sample
    starts_flag = np.ones(flat.size, dtype=bool)
    starts_flag[1:] = flat[1:] != flat[:-1]
    starts_flag[::samples] = True
    starts = np.flatnonzero(starts_flag)
    ends = np.append(starts[1:], flat.size) - 1
    label = flat[starts]
    column, first = np.divmod(starts, samples)
    last = ends - column * samples
    first, last = first + half, last - half
    duration = t_s[np.clip(last, 0, samples - 1)] - t_s[np.clip(first, 0, samples - 1)]
    keep = (label != OTHER) & (last > first) & (duration >= settings.min_segment_s - 1e-9)
    column, label, first, last, duration = (
        column[keep],
        label[keep],
        first[keep],
        last[keep],
        duration[keep],
    )
    run, robot = np.divmod(column, robots)
    dx = track.x_mm[run, last, robot] - track.x_mm[run, first, robot]
    dy = track.y_mm[run, last, robot] - track.y_mm[run, first, robot]
    heading = cumulative_heading(track.theta_rad)
    dth = heading[run, last, robot] - heading[run, first, robot]
    rate = np.where(label == STRAIGHT, np.hypot(dx, dy), np.abs(np.degrees(dth))) / duration
    return Segments(robot=robot, run=run, label=label, duration_s=duration, rate=rate)


def cumulative_heading(theta_rad: np.ndarray) -> np.ndarray:
    """Heading unwrapped along time (rad), steps across unknown poses counted as zero."""
    steps = np.nan_to_num(wrap(np.diff(theta_rad, axis=1)))
    return np.concatenate([np.zeros_like(theta_rad[:, :1]), np.cumsum(steps, axis=1)], axis=1)


def robot_rates(found: Segments, robots: int, kind: int) -> tuple[np.ndarray, np.ndarray]:
    """Per robot: the median rate of one kind of segment and how many were measured."""
    mask = found.label == kind
    rate = group_medians(found.robot[mask], found.rate[mask], robots)
    return rate, np.bincount(found.robot[mask], minlength=robots)


def farthest_from_start(track: Track) -> np.ndarray:
    """Each run's and robot's largest distance (mm) from its first known position, (runs,
    robots); 0 for a robot never known."""
    known = track.known
    first = np.argmax(known, axis=1)[:, None, :]
    x0 = np.take_along_axis(track.x_mm, first, axis=1)
    y0 = np.take_along_axis(track.y_mm, first, axis=1)
    away = np.hypot(track.x_mm - x0, track.y_mm - y0)
    return np.where(known, away, 0.0).max(axis=1)


def segments_per_run(found: Segments, runs: int, robots: int) -> np.ndarray:
    """Measured segments of each run and robot, (runs, robots)."""
    return np.bincount(found.run * robots + found.robot, minlength=runs * robots).reshape(
        runs, robots
    )


def seen_as(track: Track, known: np.ndarray) -> Track:
    """The track unknown wherever ``known`` (broadcast to its shape) is False: simulated runs
    as the camera saw the real robot, so that both are measured on the same samples."""
    hide = ~np.broadcast_to(known, track.x_mm.shape)
    return Track(
        np.where(hide, np.nan, track.x_mm),
        np.where(hide, np.nan, track.y_mm),
        np.where(hide, np.nan, track.theta_rad),
        np.where(hide, UNKNOWN_STATE, track.state),
    )


def relative_error(rate: np.ndarray, assumed: np.ndarray) -> np.ndarray:
    """(rate - assumed) / assumed; where the model holds a robot still (assumed 0), +inf for
    a measured rate (it moved all the same), NaN where nothing was measured."""
    held = assumed == 0
    out = (rate - assumed) / np.where(held, 1.0, assumed)
    return np.where(held & np.isfinite(rate), np.inf, out)


def compare_motion(
    aligned: Aligned,
    assumed_speed: np.ndarray,
    assumed_pivots: np.ndarray,
    settings: MatchSettings,
    arena_mm: tuple[float, float] | None = None,
) -> RobotMotion:
    """The real robots' measured straight speeds (against ``assumed_speed``, mm/s) and left and
    right pivot rates (against ``assumed_pivots`` (robots, 2), deg/s), and the first
    ``settings.motion_sim_runs`` simulated runs measured the same way, on the samples where
    the real robot was seen; free motion only (``arena_mm``: the arena's width and height,
    centred at the origin; None: no wall)."""
    robots = len(aligned.uid)
    step = aligned.step_s
    real = segments(aligned.t_s, aligned.real, settings, step, arena_mm)
    copies = seen_as(aligned.sim, aligned.real.known)
    measured = copies.first_runs(settings.motion_sim_runs)
    sim = segments(aligned.t_s, measured, settings, step, arena_mm)
    assumed = {STRAIGHT: assumed_speed, LEFT: assumed_pivots[:, 0], RIGHT: assumed_pivots[:, 1]}
    out = {}
    for kind in KINDS:
        rate, count = robot_rates(real, robots, kind)
        out[kind] = Measured(
            rate=rate,
            segments=count,
            assumed=assumed[kind],
            error=relative_error(rate, assumed[kind]),
            sim_rate=robot_rates(sim, robots, kind)[0],
        )
    per_run = segments_per_run(sim, measured.x_mm.shape[0], robots)
    far = farthest_from_start(copies)
    return RobotMotion(
        uid=aligned.uid,
        straight=out[STRAIGHT],
        left=out[LEFT],
        right=out[RIGHT],
        sim_segments=np.median(per_run, axis=0),
        moved_mm=farthest_from_start(aligned.real)[0],
        sim_moved_mm=np.median(far[: settings.motion_sim_runs], axis=0),
        sim_least_moved_mm=far.min(axis=0),
        sim_copies=int(far.shape[0]),
    )

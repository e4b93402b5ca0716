"""Synthetic Kilobot trajectories with known motion: straight drives, pivots about a rear leg
and still spells, with optional camera noise, as trajectory tables (DESIGN's columns); what
the matched comparison is checked and timed against (its tests and benchmark)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ohc_protocol.kilolib import TICKS_PER_SECOND

LEG_MM = 16.5
LEG_ANGLE_RAD = np.radians(125.5)
STRAIGHT, PIVOT, STILL = 0, 1, 2


def walk(
    rng: np.random.Generator,
    runs: int,
    robots: int,
    duration_s: float,
    rate_hz: float,
    speed_mm_s: float | np.ndarray,
    pivot_deg_s: float | np.ndarray,
    mean_segment_s: float = 4.0,
    start: np.ndarray | None = None,
    right_deg_s: float | np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Poses (runs, samples, robots) of robots that alternate straight, pivot and still
    segments of random (geometric) length; speeds and rates per robot (robots,): pivots turn
    left at ``pivot_deg_s`` and right at ``right_deg_s`` (default: the same)."""
    dt = 1.0 / rate_hz
    samples = int(round(duration_s * rate_hz)) + 1
    shape = (runs, samples - 1, robots)
    switch = rng.random(shape) < dt / mean_segment_s
    segment = np.cumsum(switch, axis=1)
    kind = (segment + rng.integers(0, 3, (runs, 1, robots))) % 3
    sides = rng.choice([-1.0, 1.0], size=(runs, samples, robots))
    side = np.take_along_axis(sides, segment, axis=1)
    right = pivot_deg_s if right_deg_s is None else right_deg_s
    rate = np.where(side > 0, np.radians(pivot_deg_s), np.radians(right))
    turn = np.where(kind == PIVOT, side * rate * dt, 0.0)
    if start is None:
        start = np.zeros((robots, 3))
    theta0 = np.broadcast_to(start[:, 2], (runs, 1, robots))
    theta = np.concatenate([theta0, theta0 + np.cumsum(turn, axis=1)], axis=1)
    before = theta[:, :-1]
    drive = np.where(kind == STRAIGHT, np.asarray(speed_mm_s) * dt, 0.0)
    leg = before + np.sign(turn) * LEG_ANGLE_RAD
    pivot = kind == PIVOT
    dx = drive * np.cos(before) + np.where(pivot, LEG_MM * (np.cos(leg) - np.cos(leg + turn)), 0)
    dy = drive * np.sin(before) + np.where(pivot, LEG_MM * (np.sin(leg) - np.sin(leg + turn)), 0)
    x = np.concatenate([np.zeros((runs, 1, robots)), np.cumsum(dx, axis=1)], axis=1) + start[:, 0]
    y = np.concatenate([np.zeros((runs, 1, robots)), np.cumsum(dy, axis=1)], axis=1) + start[:, 1]
    t = np.arange(samples) * dt
    return {"t_s": t, "x_mm": x, "y_mm": y, "theta_rad": theta, "kind": kind}


def add_noise(
    poses: dict[str, np.ndarray], rng: np.random.Generator, mm: float, deg: float
) -> dict[str, np.ndarray]:
    """The poses as a camera would report them: Gaussian noise on position and heading."""
    out = dict(poses)
    out["x_mm"] = poses["x_mm"] + rng.normal(0, mm, poses["x_mm"].shape)
    out["y_mm"] = poses["y_mm"] + rng.normal(0, mm, poses["y_mm"].shape)
    out["theta_rad"] = poses["theta_rad"] + rng.normal(0, np.radians(deg), poses["x_mm"].shape)
    return out


def table(poses: dict[str, np.ndarray], uids: np.ndarray | None = None) -> pd.DataFrame:
    """Poses (runs, samples, robots) as a trajectory table, one row per run, sample and robot."""
    runs, samples, robots = poses["x_mm"].shape
    uids = np.arange(robots) if uids is None else np.asarray(uids)
    t = poses["t_s"]
    return pd.DataFrame(
        {
            "run": np.repeat(np.arange(runs), samples * robots),
            "t_s": np.tile(np.repeat(t, robots), runs),
            "tick": np.tile(
                np.repeat(np.rint(t * TICKS_PER_SECOND).astype(np.int64), robots), runs
            ),
            "uid": np.tile(uids, runs * samples),
            "x_mm": poses["x_mm"].ravel(),
            "y_mm": poses["y_mm"].ravel(),
            "theta_rad": poses["theta_rad"].ravel(),
            "state": np.zeros(runs * samples * robots, dtype=np.int8),
        }
    )

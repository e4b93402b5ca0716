"""Driving robots back to where they started, with the calibration program and the camera.

Measuring motions moves the robots; after a while some wander towards each other or a wall,
where a push spoils what is measured. ``go_home`` brings every robot back near its home
position: the camera gives its pose, it pivots towards home (left or right, whichever is
shorter, for as many ticks as its pivot rate says) and then drives straight for as many
ticks as its speed says, each robot with its own values and durations (addressed DRIVE
commands of the calibration program). Two passes bring a robot within a centimetre or so;
a robot without known rates, or not seen, stays where it is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ohc_protocol.calibration_program import CALIBRATION_TYPE, Drive
from ohc_protocol.kilolib import TICKS_PER_SECOND
from station.backend import Backend
from station.procedures.calibration import tracks as tr
from vision_tracker.tracker import wrap_angle

CLOSE_MM = 15.0  # a robot this near home stays
MAX_DRIVE_S = 20.0  # the longest drive home (lab s)
LOOK_S = 0.5  # lab seconds the camera looks for the poses
WATCH_S = 0.2  # lab seconds between the frames watched while robots drive home


@dataclass(frozen=True)
class HomingPlan:
    """What each robot (robots,) moves with: pivot values and rates (deg/s) per side, the
    straight pair (robots, 2) and its speed (mm/s); NaN where not known."""

    turn_values: np.ndarray  # (robots, 2): left, right
    turn_rates: np.ndarray  # (robots, 2) deg/s
    straight: np.ndarray  # (robots, 2)
    speed: np.ndarray  # (robots,)


def go_home(
    backend: Backend,
    uids: np.ndarray,
    home: np.ndarray,
    plan: HomingPlan,
    next_sequence,
    command_s: float,
    passes: int = 2,
) -> np.ndarray:
    """Drive every robot towards ``home`` (robots, 2: x_mm, y_mm); returns each robot's
    distance from home afterwards (NaN: not seen). ``next_sequence()`` gives command
    sequence numbers."""
    for _ in range(passes):
        x, y, theta = poses_now(backend, uids)
        dx, dy = home[:, 0] - x, home[:, 1] - y
        away = np.hypot(dx, dy)
        moving = np.isfinite(away) & (away > CLOSE_MM) & np.isfinite(plan.speed)
        if not moving.any():
            break
        turn = wrap_angle(np.arctan2(dy, dx) - theta)
        side = np.where(turn > 0, 0, 1)
        rows = np.arange(uids.size)
        # The shorter way round, or the longer one where that side's rate is not known.
        known = np.isfinite(plan.turn_rates[rows, side]) & (plan.turn_rates[rows, side] > 0)
        side = np.where(known, side, 1 - side)
        angle = np.where(known, np.abs(turn), 2 * np.pi - np.abs(turn))
        rate = np.radians(plan.turn_rates[rows, side])
        value = plan.turn_values[rows, side]
        with np.errstate(all="ignore"):
            ticks = angle / rate * TICKS_PER_SECOND
        pivot = moving & np.isfinite(ticks) & (ticks >= 1)
        left = np.where(side == 0, value, 0)
        right = np.where(side == 1, value, 0)
        _drive(backend, uids, pivot, left, right, ticks, next_sequence, command_s)
        x, y, theta = poses_now(backend, uids)
        dx, dy = home[:, 0] - x, home[:, 1] - y
        along = dx * np.cos(theta) + dy * np.sin(theta)  # how far home lies ahead
        with np.errstate(all="ignore"):
            ticks = np.minimum(along / plan.speed, MAX_DRIVE_S) * TICKS_PER_SECOND
        drive = moving & np.isfinite(ticks) & (ticks >= 1)
        _drive(
            backend, uids, drive, plan.straight[:, 0], plan.straight[:, 1], ticks,
            next_sequence, command_s,
        )  # fmt: skip
    x, y, _ = poses_now(backend, uids)
    return np.hypot(home[:, 0] - x, home[:, 1] - y)


def poses_now(backend: Backend, uids: np.ndarray):
    """Each robot's median pose over a short look (NaN where not seen)."""
    look = tr.record(backend, LOOK_S, LOOK_S / 5, uids)
    return tr.column_median(look.x_mm), tr.column_median(look.y_mm), tr.mean_heading(look)


def _drive(backend, uids, mask, left, right, ticks, next_sequence, command_s) -> None:
    """Addressed DRIVE commands for the robots in ``mask``; waits until the longest is done."""
    rows = np.flatnonzero(mask)
    if rows.size == 0:
        return
    for row in rows:
        command = Drive(
            int(uids[row]),
            next_sequence(),
            int(left[row]),
            int(right[row]),
            int(min(round(ticks[row]), 0xFFFF)),
        )
        backend.send_message(CALIBRATION_TYPE, command.to_message().data, command_s)
    longest = float(np.max(ticks[rows])) / TICKS_PER_SECOND
    # Wait watching: the tracker follows the robots while they move (it searches near
    # where it saw them last; a robot that moved far while unwatched is found again late).
    for _ in backend.observe(
        max(0.0, longest - (rows.size - 1) * command_s) + 0.3, every_s=WATCH_S
    ):
        pass

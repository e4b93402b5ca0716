"""Multi-robot tracking: poses through missed frames, jump rejection, lost and re-acquired robots.

State is kept as arrays over the roster's robots, so an update costs a few numpy operations
whatever the swarm size. A robot not seen in a frame is predicted from its recent motion
(constant velocity, capped at the speed limit) and marked ``predicted``; after
``lost_after_s`` without a detection it is ``lost`` (its pose NaN) until seen again. A
detection farther from the prediction than the robot could have moved is rejected.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

UNSEEN, SEEN, PREDICTED, LOST = 0, 1, 2, 3
STATE_NAMES = ("unseen", "seen", "predicted", "lost")


class TrackerConfig(BaseModel):
    """Motion limits (mm/s, deg/s), the jump allowance (mm), the lost timeout (s), smoothing."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    max_speed_mm_s: float = Field(40.0, gt=0)
    max_turn_deg_s: float = Field(180.0, gt=0)
    jump_margin_mm: float = Field(10.0, ge=0)
    lost_after_s: float = Field(2.0, gt=0)
    velocity_smoothing: float = Field(0.5, gt=0, le=1)


@dataclass(frozen=True)
class TrackEvent:
    """Something the user should hear about once: an unknown or duplicated tag, a jump, a loss."""

    kind: str
    t_s: float
    tag: int
    uid: int | None
    message: str


@dataclass(frozen=True)
class PoseBatch:
    """Poses of the tracked robots at one time: arrays (robots,) in mm, rad and state codes."""

    t_s: float
    tick: int
    uid: np.ndarray
    x_mm: np.ndarray
    y_mm: np.ndarray
    theta_rad: np.ndarray
    state: np.ndarray

    def __len__(self) -> int:
        return len(self.uid)

    def state_names(self) -> np.ndarray:
        """The state of each robot as text: seen, predicted or lost."""
        return np.asarray(STATE_NAMES, dtype=object)[self.state]


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angles folded into [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


class Tracker:
    """Keeps every roster robot's pose, velocity and state from frame to frame."""

    def __init__(
        self, uids: np.ndarray, tags: np.ndarray | None = None, config: TrackerConfig | None = None
    ) -> None:
        self.config = config or TrackerConfig()
        self.uids = np.asarray(uids, dtype=np.int64)
        n = len(self.uids)
        self.tags = np.full(n, -1, np.int64) if tags is None else np.asarray(tags, np.int64)
        self.pose = np.full((n, 3), np.nan)  # x_mm, y_mm, theta_rad at t_seen
        self.velocity = np.zeros((n, 3))  # mm/s, mm/s, rad/s
        self.t_seen = np.full(n, np.nan)
        self.state = np.zeros(n, dtype=np.int8)

    def predict(self, t_s: float) -> np.ndarray:
        """Predicted poses (robots, 3) at time t_s from the last detection and velocity."""
        dt = np.nan_to_num(t_s - self.t_seen, nan=0.0)[:, None]
        c = self.config
        speed = np.hypot(self.velocity[:, 0], self.velocity[:, 1])
        scale = np.minimum(1.0, c.max_speed_mm_s / np.maximum(speed, 1e-12))
        turn = np.clip(
            self.velocity[:, 2], -np.deg2rad(c.max_turn_deg_s), np.deg2rad(c.max_turn_deg_s)
        )
        step = np.column_stack([self.velocity[:, :2] * scale[:, None], turn]) * dt
        pose = self.pose + step
        pose[:, 2] = wrap_angle(pose[:, 2])
        return pose

    def tracked(self) -> np.ndarray:
        """Mask of robots with a live track (seen or predicted)."""
        return (self.state == SEEN) | (self.state == PREDICTED)

    def update(
        self, t_s: float, rows: np.ndarray, poses: np.ndarray, tick: int = 0
    ) -> tuple[PoseBatch, list[TrackEvent]]:
        """Take one frame's detections (roster rows (M,), poses (M, 3)) and return all poses."""
        rows = np.asarray(rows, dtype=np.int64)
        poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        events: list[TrackEvent] = []
        predicted = self.predict(t_s)
        rows, poses = self._one_per_robot(t_s, rows, poses, predicted, events)
        c = self.config
        live = self.tracked()[rows]
        dt = np.nan_to_num(t_s - self.t_seen[rows], nan=0.0)
        allowed = c.max_speed_mm_s * dt + c.jump_margin_mm
        jump = np.hypot(*(poses[:, :2] - predicted[rows, :2]).T)
        rejected = live & (jump > allowed)
        for row, distance in zip(rows[rejected], jump[rejected], strict=True):
            events.append(
                TrackEvent(
                    "rejected_jump",
                    t_s,
                    int(self.tags[row]),
                    int(self.uids[row]),
                    f"robot {self.uids[row]}: detection {distance:.1f} mm from its prediction "
                    "rejected",
                )
            )
        rows, poses, live, dt = rows[~rejected], poses[~rejected], live[~rejected], dt[~rejected]
        self._accept(rows, poses, live, dt, t_s, events)
        return self._batch(t_s, tick, predicted, rows, events), events

    def _one_per_robot(self, t_s, rows, poses, predicted, events):
        """Keep one detection per robot: the one nearest its prediction, none if untracked."""
        unique, counts = np.unique(rows, return_counts=True)
        doubled = unique[counts > 1]
        if len(doubled) == 0:
            return rows, poses
        keep = ~np.isin(rows, doubled)
        for row in doubled:  # rare: only robots whose tag id appears twice in the frame
            at = np.flatnonzero(rows == row)
            events.append(
                TrackEvent(
                    "duplicate_tag",
                    t_s,
                    int(self.tags[row]),
                    int(self.uids[row]),
                    f"robot {self.uids[row]}: its tag appears {len(at)} times in one frame",
                )
            )
            if self.tracked()[row]:
                distance = np.hypot(*(poses[at, :2] - predicted[row, :2]).T)
                keep[at[np.argmin(distance)]] = True
        return rows[keep], poses[keep]

    def _accept(self, rows, poses, live, dt, t_s, events) -> None:
        """Store accepted detections, smoothing velocities of robots tracked before."""
        c = self.config
        moving = live & (dt > 0)
        step = poses - self.pose[rows]
        step[:, 2] = wrap_angle(step[:, 2])
        safe_dt = np.where(moving, dt, 1.0)[:, None]
        instant = np.where(moving[:, None], step / safe_dt, 0.0)
        a = c.velocity_smoothing
        self.velocity[rows] = np.where(
            moving[:, None], a * instant + (1 - a) * self.velocity[rows], 0.0
        )
        for row in rows[self.state[rows] == LOST]:
            events.append(
                TrackEvent(
                    "reacquired",
                    t_s,
                    int(self.tags[row]),
                    int(self.uids[row]),
                    f"robot {self.uids[row]} re-acquired",
                )
            )
        self.pose[rows] = poses
        self.t_seen[rows] = t_s
        self.state[rows] = SEEN

    def _batch(self, t_s, tick, predicted, seen_rows, events) -> PoseBatch:
        """Mark the robots not seen now as predicted or lost and collect every tracked pose."""
        unseen_now = self.tracked()
        unseen_now[seen_rows] = False
        overdue = unseen_now & (t_s - self.t_seen > self.config.lost_after_s)
        for row in np.flatnonzero(overdue):
            events.append(
                TrackEvent(
                    "lost",
                    t_s,
                    int(self.tags[row]),
                    int(self.uids[row]),
                    f"robot {self.uids[row]} lost: not seen for {t_s - self.t_seen[row]:.2f} s",
                )
            )
        self.state[unseen_now & ~overdue] = PREDICTED
        self.state[overdue] = LOST
        pose = np.where((self.state == SEEN)[:, None], self.pose, predicted)
        pose[self.state == LOST] = np.nan
        show = self.state != UNSEEN
        return PoseBatch(
            t_s=float(t_s),
            tick=int(tick),
            uid=self.uids[show],
            x_mm=pose[show, 0],
            y_mm=pose[show, 1],
            theta_rad=pose[show, 2],
            state=self.state[show].copy(),
        )

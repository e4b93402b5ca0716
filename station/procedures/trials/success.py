"""Successes as the camera sees them: a robot near the field's minimum that has stopped there.

Real robots do not report, so a success is judged from the poses alone: a robot succeeds
the first time it has stayed within ``still_mm`` of one place for ``still_s`` lab seconds,
that place within ``radius_mm`` of the minimum. Its time to success is when that stay began.
Positions are kept for the last ``still_s`` seconds as one (samples, robots, 2) ring.
"""

from __future__ import annotations

import numpy as np

from station.procedures.trials.field import MinimumDistance
from station.procedures.trials.spec import SuccessSpec


class CameraSuccess:
    """Judges every robot of ``uids`` at each sample (vectorised over robots)."""

    def __init__(
        self, uids: np.ndarray, distance: MinimumDistance, rule: SuccessSpec, sample_s: float
    ) -> None:
        self.uids = np.sort(np.asarray(uids, dtype=np.int64))
        self.distance = distance
        self.rule = rule
        window = max(2, int(np.ceil(rule.still_s / sample_s)) + 2)
        self._xy = np.full((window, len(self.uids), 2), np.nan)
        self._t = np.full(window, np.nan)
        self._next = 0
        self.success_t_s = np.full(len(self.uids), np.nan)
        self.last_distance_mm = np.full(len(self.uids), np.nan)
        self.first_xy = np.full((len(self.uids), 2), np.nan)
        self.moved_mm = np.zeros(len(self.uids))  # farthest from where each was first seen

    def update(
        self,
        t_s: float,
        uid: np.ndarray,
        x_mm: np.ndarray,
        y_mm: np.ndarray,
        field_t_s: float | None = None,
    ) -> None:
        """Take one sample (robots missing from it count as unknown at ``t_s``); a moving
        field's events are placed at ``field_t_s`` (default ``t_s``), the world's time."""
        slot = self._next % len(self._t)
        self._next += 1
        rows = np.searchsorted(self.uids, uid)
        inside = rows < len(self.uids)
        ours = inside & (self.uids[np.minimum(rows, len(self.uids) - 1)] == uid)
        self._xy[slot] = np.nan
        self._xy[slot, rows[ours], 0] = np.asarray(x_mm)[ours]
        self._xy[slot, rows[ours], 1] = np.asarray(y_mm)[ours]
        self._t[slot] = t_s
        here = self._xy[slot]
        known = np.isfinite(here[:, 0])
        when = t_s if field_t_s is None else field_t_s
        self.last_distance_mm[known] = self.distance(here[known, 0], here[known, 1], when)
        new = known & np.isnan(self.first_xy[:, 0])
        self.first_xy[new] = here[new]
        away = np.hypot(*(here[known] - self.first_xy[known]).T)
        self.moved_mm[known] = np.maximum(self.moved_mm[known], away)
        self._judge(t_s, slot)

    def _judge(self, t_s: float, slot: int) -> None:
        """Mark robots that have been still near the minimum for the whole window."""
        rule = self.rule
        in_window = np.isfinite(self._t) & (self._t >= t_s - rule.still_s - 1e-9)
        oldest = np.nanmin(np.where(in_window, self._t, np.nan))
        if t_s - oldest < rule.still_s - 1e-9:
            return  # not yet a whole window of samples
        here = self._xy[slot]
        past = self._xy[in_window]
        moved = np.hypot(past[..., 0] - here[:, 0], past[..., 1] - here[:, 1])
        # NaN (unseen at some sample) makes a robot not provably still: it fails the test
        still = np.all(moved <= rule.still_mm, axis=0)
        near = self.last_distance_mm <= rule.radius_mm
        new = still & near & np.isnan(self.success_t_s)
        self.success_t_s[new] = oldest

    def results(self) -> dict[str, dict[str, float]]:
        """Per uid: the time to success (s, only robots that succeeded), the last distance to
        the minimum and how far the robot got from where it was first seen (mm)."""
        done = np.isfinite(self.success_t_s)
        return {
            "times_to_success_s": {
                str(u): float(t)
                for u, t in zip(self.uids[done], self.success_t_s[done], strict=True)
            },
            "final_distance_to_minimum_mm": {
                str(u): (None if np.isnan(d) else float(d))
                for u, d in zip(self.uids, self.last_distance_mm, strict=True)
            },
            "moved_mm": {str(u): float(d) for u, d in zip(self.uids, self.moved_mm, strict=True)},
        }

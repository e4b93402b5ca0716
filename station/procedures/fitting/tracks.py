"""The robots' motion as a real run's tracks show it: straight speed and pivot rates per robot.

matching's segments (``matching.motion``) of the real run; a robot's figure is the median over
its segments of a kind, its 90% interval a bootstrap over those segments (resampled within
each robot and kind). A robot with no segment of a kind has no figure (NaN).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from station.procedures.matching.align import Aligned
from station.procedures.matching.context import MatchSettings
from station.procedures.matching.motion import LEFT, RIGHT, STRAIGHT, segments
from station.procedures.matching.stats import group_medians, nan_quantiles

KINDS = (STRAIGHT, LEFT, RIGHT)
KEYS = ("speed_mm_s", "left_deg_s", "right_deg_s")
BOOTSTRAP = 400


@dataclass(frozen=True)
class TrackMotion:
    """Per robot (robots, 3: speed mm/s, left and right pivot deg/s): median, 90% interval,
    segments measured."""

    uid: np.ndarray
    rate: np.ndarray
    low: np.ndarray
    high: np.ndarray
    segments: np.ndarray


def measure_tracks(
    aligned: Aligned, settings: MatchSettings, rng: np.random.Generator
) -> TrackMotion:
    """The real run's motion figures with bootstrap intervals."""
    robots = len(aligned.uid)
    found = segments(aligned.t_s, aligned.real, settings, aligned.step_s)
    kind_index = np.searchsorted(np.array(KINDS), found.label)
    group = found.robot * len(KINDS) + kind_index  # robot-major, then kind
    groups = robots * len(KINDS)
    order = np.argsort(group, kind="stable")
    group, rate = group[order], found.rate[order]
    count = np.bincount(group, minlength=groups)
    first = np.concatenate([[0], np.cumsum(count)[:-1]])
    median = group_medians(group, rate, groups)
    picks = first[group][None] + np.floor(rng.random((BOOTSTRAP, group.size)) * count[group][None])
    drawn = rate[picks.astype(np.int64)]
    labels = (np.arange(BOOTSTRAP)[:, None] * groups + group[None]).reshape(-1)
    boot = group_medians(labels, drawn.reshape(-1), BOOTSTRAP * groups).reshape(BOOTSTRAP, groups)
    low, high = nan_quantiles(boot, (0.05, 0.95))
    shape = (robots, len(KINDS))
    return TrackMotion(
        uid=aligned.uid,
        rate=median.reshape(shape),
        low=np.where(count > 0, low, np.nan).reshape(shape),
        high=np.where(count > 0, high, np.nan).reshape(shape),
        segments=count.reshape(shape),
    )

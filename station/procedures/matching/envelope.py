"""Per robot over time: the real position against the ensemble of its simulated positions.

Definitions, at every grid time and for every robot:
- the ensemble median: the coordinate-wise median of the members' positions (mm);
- the spread: the median distance of the members to that median (mm);
- the envelope: the disc around the ensemble median whose radius is the ``coverage``
  quantile (0.9 by default) of the members' distances to the median, so it holds that share
  of the members, and never smaller than ``floor_mm`` (the tracking precision);
- the real robot is inside when its distance to the median is at most that radius.
A robot's share inside is over the times where both its real pose and the ensemble are
known. The members are scored the same way, against the same envelope, for a baseline.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from station.procedures.matching.align import Aligned
from station.procedures.matching.stats import nan_quantiles, percentile_of


@dataclass(frozen=True)
class EnvelopeSeries:
    """Time series (samples, robots), mm: the ensemble median and envelope, the real distance."""

    median_x_mm: np.ndarray
    median_y_mm: np.ndarray
    spread_mm: np.ndarray
    radius_mm: np.ndarray
    distance_mm: np.ndarray  # real position to the ensemble median; NaN where unknown
    inside: np.ndarray  # bool; False where unknown
    valid: np.ndarray  # bool: real and ensemble known


@dataclass(frozen=True)
class RobotEnvelope:
    """Per robot (robots,): how the real robot sat in its ensemble's envelope."""

    uid: np.ndarray
    share_inside: np.ndarray  # share of known times inside the envelope (0..1)
    median_distance_mm: np.ndarray
    rmse_mm: np.ndarray
    max_distance_mm: np.ndarray
    median_spread_mm: np.ndarray
    distance_to_spread: np.ndarray  # median over time of distance / spread
    member_share_median: np.ndarray  # the members' own share inside, median over runs
    share_percentile: np.ndarray  # the real share among the members' shares, 0..100


@dataclass(frozen=True)
class EnvelopeResult:
    """The envelope comparison: series, per-robot figures, the swarm's share, the outliers."""

    coverage: float
    floor_mm: float
    series: EnvelopeSeries
    robots: RobotEnvelope
    swarm_share_inside: float  # over every known (time, robot) of the real run
    member_shares: np.ndarray  # (runs, robots): each member's share inside
    most_divergent: tuple[int, ...]  # uids, the one leaving the envelope most first
    median_run: int  # index of the member closest to the ensemble median on average

    @property
    def robots_inside(self) -> np.ndarray:
        """Share of the known robots inside their envelope at each time (samples,)."""
        known = self.series.valid.sum(axis=1)
        return np.divide(
            self.series.inside.sum(axis=1), known, out=np.full(known.shape, np.nan), where=known > 0
        )


def _mean_where(values: np.ndarray, mask: np.ndarray, axis: int) -> np.ndarray:
    """Mean of ``values`` where ``mask`` holds, NaN where it never does."""
    count = mask.sum(axis=axis)
    total = np.where(mask, values, 0.0).sum(axis=axis)
    return np.divide(total, count, out=np.full(count.shape, np.nan), where=count > 0)


def envelope_series(
    aligned: Aligned, coverage: float, floor_mm: float
) -> tuple[EnvelopeSeries, np.ndarray, int]:
    """The envelope over time, each member's inside flags (runs, samples, robots; NaN where
    unknown) and the member closest to the median on average (the median run)."""
    sim, real = aligned.sim, aligned.real
    median_x, median_y = nan_quantiles(sim.x_mm, (0.5,))[0], nan_quantiles(sim.y_mm, (0.5,))[0]
    members = np.hypot(sim.x_mm - median_x, sim.y_mm - median_y)
    spread, radius = nan_quantiles(members, (0.5, coverage))
    radius = np.fmax(radius, floor_mm)
    limit = radius * (1 + 1e-9)  # members at the radius itself stay inside despite rounding
    distance = np.hypot(real.x_mm[0] - median_x, real.y_mm[0] - median_y)
    valid = ~np.isnan(distance)
    inside = valid & (distance <= limit)
    member_inside = members <= limit
    series = EnvelopeSeries(median_x, median_y, spread, radius, distance, inside, valid)
    known = ~np.isnan(members)
    mean_distance = np.where(known, members, 0).sum(axis=(1, 2)) / np.maximum(
        known.sum(axis=(1, 2)), 1
    )
    median_run = int(np.argmin(np.where(known.any(axis=(1, 2)), mean_distance, np.inf)))
    return series, np.where(known, member_inside, np.nan), median_run


def rank_divergent(share: np.ndarray, ratio: np.ndarray, uid: np.ndarray, count: int) -> tuple:
    """The ``count`` uids with the least share inside (ties: the larger distance to spread)."""
    order = np.lexsort((-np.nan_to_num(ratio, nan=-np.inf), np.nan_to_num(share, nan=np.inf)))
    return tuple(int(u) for u in uid[order[:count]])


def compare_envelope(
    aligned: Aligned, coverage: float = 0.9, floor_mm: float = 5.0, most_divergent: int = 3
) -> EnvelopeResult:
    """Envelope shares and distances per robot, the swarm's share, the most divergent robots."""
    series, member_inside, median_run = envelope_series(aligned, coverage, floor_mm)
    valid, distance = series.valid, series.distance_mm
    share = _mean_where(series.inside.astype(float), valid, axis=0)
    floor = max(floor_mm, 1e-9)
    ratio_t = distance / np.fmax(series.spread_mm, floor)
    ratio = nan_quantiles(np.where(valid, ratio_t, np.nan), (0.5,))[0]
    member_known = ~np.isnan(member_inside)
    member_shares = _mean_where(np.nan_to_num(member_inside), member_known, axis=1)
    percentile = percentile_of(share, member_shares)
    robots = RobotEnvelope(
        uid=aligned.uid,
        share_inside=share,
        median_distance_mm=nan_quantiles(np.where(valid, distance, np.nan), (0.5,))[0],
        rmse_mm=np.sqrt(_mean_where(np.square(np.nan_to_num(distance)), valid, axis=0)),
        max_distance_mm=np.where(
            valid.any(axis=0), np.where(valid, distance, -np.inf).max(0), np.nan
        ),
        median_spread_mm=nan_quantiles(np.where(valid, series.spread_mm, np.nan), (0.5,))[0],
        distance_to_spread=ratio,
        member_share_median=nan_quantiles(member_shares, (0.5,))[0],
        share_percentile=percentile,
    )
    swarm = float(series.inside.sum() / valid.sum()) if valid.any() else float("nan")
    return EnvelopeResult(
        coverage=coverage,
        floor_mm=floor_mm,
        series=series,
        robots=robots,
        swarm_share_inside=swarm,
        member_shares=member_shares,
        most_divergent=rank_divergent(share, ratio, aligned.uid, most_divergent),
        median_run=median_run,
    )

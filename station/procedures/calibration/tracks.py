"""What the camera saw during one motion, as arrays, and the motion figures measured from it.

``record`` collects a backend's pose batches for a while into ``Tracks``: sample times and
poses shaped (samples, robots), NaN wherever a robot was not *seen* (a tracker's prediction
is a guess, so it is left out). The figures are vectorised over robots, each NaN for a robot
with too few sightings: heading rate (a line fit of the unwrapped heading, rad/s), a circle
fit of the path (centre, radius and the angular rate about the centre), straight speed (a
line fit of the position, mm/s) and displacement.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from calibration.columns import column_mean, column_median
from station.backend import Backend, PoseBatch
from vision_tracker.tracker import SEEN, wrap_angle

MIN_SAMPLES = 4  # sightings a robot needs for any figure
MIN_SEEN_SHARE = 0.5  # of the samples: fewer means the robot left the view or hid its tag
OUTLIER_MADS = 3.0  # a heading this many robust deviations off its line is a stray sample
AGREEMENT_SDS = 4.0  # heading and path rates further apart than this (in sds) disagree


@dataclass(frozen=True)
class Tracks:
    """Poses of the robots ``ids`` (the backend's uids) at times ``t_s`` (samples,), in arena
    mm and rad, arrays (samples, robots) with NaN where a robot was not seen."""

    ids: np.ndarray
    t_s: np.ndarray
    x_mm: np.ndarray
    y_mm: np.ndarray
    theta_rad: np.ndarray

    def since(self, t_s: float) -> Tracks:
        """The samples from lab time ``t_s`` on."""
        keep = self.t_s >= t_s
        return Tracks(
            self.ids, self.t_s[keep], self.x_mm[keep], self.y_mm[keep], self.theta_rad[keep]
        )

    @property
    def seen(self) -> np.ndarray:
        """(samples, robots) bool: where each robot was seen."""
        return ~np.isnan(self.x_mm)

    @property
    def seen_share(self) -> np.ndarray:
        """(robots,) share of the samples in which each robot was seen (0 without samples)."""
        if self.t_s.size == 0:
            return np.zeros(self.ids.size)
        return self.seen.mean(axis=0)

    @property
    def measurable(self) -> np.ndarray:
        """(robots,) bool: seen often enough to measure (enough sightings, most samples)."""
        counts = self.seen.sum(axis=0)
        return (counts >= MIN_SAMPLES) & (self.seen_share >= MIN_SEEN_SHARE)


def tracks_from_batches(batches: Iterable[PoseBatch], ids: np.ndarray) -> Tracks:
    """Stack pose batches into ``Tracks`` of the robots ``ids``; other uids are ignored."""
    ids = np.asarray(ids, dtype=np.int64)
    order = np.argsort(ids)
    times, columns = [], []
    for batch in batches:
        uid = np.asarray(batch.uid, dtype=np.int64)
        at = np.searchsorted(ids, uid, sorter=order).clip(0, max(ids.size - 1, 0))
        known = (ids.size > 0) & (ids[order[at]] == uid) & (np.asarray(batch.state) == SEEN)
        row = np.full((3, ids.size), np.nan)
        cols = order[at[known]]
        row[0, cols] = np.asarray(batch.x_mm)[known]
        row[1, cols] = np.asarray(batch.y_mm)[known]
        row[2, cols] = np.asarray(batch.theta_rad)[known]
        times.append(batch.t_s)
        columns.append(row)
    if not columns:
        empty = np.zeros((0, ids.size))
        return Tracks(ids, np.zeros(0), empty, empty.copy(), empty.copy())
    stack = np.stack(columns)  # (samples, 3, robots)
    return Tracks(ids, np.asarray(times, float), stack[:, 0], stack[:, 1], stack[:, 2])


def record(
    backend: Backend, duration_s: float, every_s: float, ids: np.ndarray, settle_s: float = 0.0
) -> Tracks:
    """Observe ``backend`` for ``duration_s`` lab s, a sample every ``every_s``, keeping the
    samples from ``settle_s`` after the start on (frames that reach the station late may
    still show the motion before)."""
    start = backend.clock.now()
    tracks = tracks_from_batches(backend.observe(duration_s, every_s=every_s), ids)
    return tracks.since(start + settle_s)


# ----- figures ---------------------------------------------------------------------------
def unwrapped_heading(tracks: Tracks) -> np.ndarray:
    """(samples, robots) heading with the 2 pi jumps removed between sightings; NaN unseen."""
    theta = tracks.theta_rad
    seen = tracks.seen
    if theta.shape[0] == 0:  # an empty window: nothing to unwrap
        return theta.copy()
    index = np.where(seen, np.arange(theta.shape[0])[:, None], 0)
    np.maximum.accumulate(index, axis=0, out=index)
    previous = np.take_along_axis(theta, np.vstack([index[:1], index[:-1]]), axis=0)
    step = np.where(seen, wrap_angle(theta - previous), 0.0)
    step[0] = 0.0
    first = np.take_along_axis(theta, _first_seen(seen)[None, :], axis=0)[0]
    unwrapped = np.nan_to_num(first) + np.cumsum(np.nan_to_num(step), axis=0)
    return np.where(seen, unwrapped, np.nan)


def line_fit(t_s: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares slope and intercept (robots,) of ``values`` (samples, robots) against
    ``t_s``, over each robot's non-NaN samples; NaN with fewer than MIN_SAMPLES."""
    valid = ~np.isnan(values)
    n = valid.sum(axis=0)
    t = np.where(valid, t_s[:, None], 0.0)
    v = np.where(valid, values, 0.0)
    t_mean = t.sum(axis=0) / np.maximum(n, 1)
    v_mean = v.sum(axis=0) / np.maximum(n, 1)
    dt = np.where(valid, t - t_mean, 0.0)
    sxx = (dt * dt).sum(axis=0)
    slope = (dt * np.where(valid, v - v_mean, 0.0)).sum(axis=0) / np.where(sxx > 0, sxx, np.nan)
    slope = np.where(n >= MIN_SAMPLES, slope, np.nan)
    return slope, v_mean - slope * t_mean


def robust_line_fit(
    t_s: np.ndarray, values: np.ndarray, passes: int = 2
) -> tuple[np.ndarray, np.ndarray]:
    """``line_fit`` that drops outliers: after each fit, samples farther from the line than
    OUTLIER_MADS robust deviations (median absolute deviation) are left out."""
    slope, intercept = line_fit(t_s, values)
    for _ in range(passes):
        residual = values - (intercept + slope * t_s[:, None])
        mad = column_median(np.abs(residual)) * 1.4826
        keep = np.abs(residual) <= OUTLIER_MADS * np.maximum(mad, 1e-9)
        slope, intercept = line_fit(t_s, np.where(keep, values, np.nan))
    return slope, intercept


def heading_rate(tracks: Tracks) -> np.ndarray:
    """(robots,) heading rate, rad/s (counter-clockwise positive), robust to stray headings."""
    return robust_line_fit(tracks.t_s, unwrapped_heading(tracks))[0]


def straight_heading_rate(tracks: Tracks) -> np.ndarray:
    """(robots,) heading rate of a straight drive, rad/s: the line fit of the tag's heading
    and the path's curvature times the speed (a quadratic fit of the sideways offset),
    combined by their precision. A tag's heading can err by a degree, slowly, as it crosses
    the image; its centre errs less, so on a drive of several seconds the path says as much
    or more. Where the two disagree beyond their precision, the heading alone is kept."""
    t = tracks.t_s
    heading = unwrapped_heading(tracks)
    slope, intercept = robust_line_fit(t, heading)
    var_h = _slope_variance(t, heading - (intercept + slope * t[:, None]))
    vx, vy = velocity(tracks)
    v = np.hypot(vx, vy)
    with np.errstate(all="ignore"):
        ux, uy = vx / v, vy / v
        side = (tracks.y_mm - column_mean(tracks.y_mm)) * ux
        side -= (tracks.x_mm - column_mean(tracks.x_mm)) * uy
        rate_c, var_c = _curvature_rate(t, side, v)
        agree = np.abs(rate_c - slope) <= AGREEMENT_SDS * np.sqrt(var_h + var_c)
        combined = (slope / var_h + rate_c / var_c) / (1 / var_h + 1 / var_c)
    usable = agree & np.isfinite(combined)
    return np.where(usable, combined, slope)


def _slope_variance(t: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """Variance of a fitted line's slope from its residuals (samples, robots)."""
    valid = ~np.isnan(residual)
    n = valid.sum(axis=0)
    t_mean = np.where(valid, t[:, None], 0.0).sum(axis=0) / np.maximum(n, 1)
    sxx = (np.where(valid, t[:, None] - t_mean, 0.0) ** 2).sum(axis=0)
    variance = np.nansum(residual**2, axis=0) / np.maximum(n - 2, 1)
    with np.errstate(all="ignore"):
        return np.where(n >= MIN_SAMPLES, variance / sxx, np.nan)


def _curvature_rate(t: np.ndarray, side: np.ndarray, speed: np.ndarray):
    """Heading rate (rad/s) from sideways offsets (samples, robots) = a + b t + c t^2, as
    2 c / speed, and its variance; NaN where too few samples."""
    valid = ~np.isnan(side)
    centred = t - t.mean() if t.size else t
    basis = np.stack([np.ones_like(centred), centred, centred**2], axis=-1)  # (samples, 3)
    w = valid.astype(float)
    normal = np.einsum("sr,si,sj->rij", w, basis, basis)
    rhs = np.einsum("sr,si,sr->ri", w, basis, np.nan_to_num(side))
    ok = (valid.sum(axis=0) > MIN_SAMPLES) & (np.abs(np.linalg.det(normal)) > 1e-12)
    rate = np.full(side.shape[1], np.nan)
    variance = np.full(side.shape[1], np.nan)
    if ok.any():
        inverse = np.linalg.inv(normal[ok])
        coefficients = np.einsum("rij,rj->ri", inverse, rhs[ok])
        residual = np.where(valid[:, ok], side[:, ok] - basis @ coefficients.T, np.nan)
        sigma2 = np.nansum(residual**2, axis=0) / np.maximum(valid[:, ok].sum(axis=0) - 3, 1)
        rate[ok] = 2 * coefficients[:, 2] / speed[ok]
        variance[ok] = 4 * sigma2 * inverse[:, 2, 2] / speed[ok] ** 2
    return rate, variance


def velocity(tracks: Tracks) -> tuple[np.ndarray, np.ndarray]:
    """(robots,) x and y velocity from line fits of the position, mm/s."""
    return line_fit(tracks.t_s, tracks.x_mm)[0], line_fit(tracks.t_s, tracks.y_mm)[0]


def speed(tracks: Tracks) -> np.ndarray:
    """(robots,) straight speed: the magnitude of the fitted velocity, mm/s."""
    vx, vy = velocity(tracks)
    return np.hypot(vx, vy)


def displacement(tracks: Tracks) -> np.ndarray:
    """(robots,) distance from the first to the last sighting, mm (NaN if never seen)."""
    seen = tracks.seen
    if seen.shape[0] == 0:
        return np.full(seen.shape[1], np.nan)
    first, last = _first_seen(seen), _last_seen(seen)
    pick = lambda a, i: np.take_along_axis(a, i[None, :], axis=0)[0]  # noqa: E731
    dx = pick(tracks.x_mm, last) - pick(tracks.x_mm, first)
    dy = pick(tracks.y_mm, last) - pick(tracks.y_mm, first)
    return np.hypot(dx, dy)


def crowded(tracks: Tracks, within_mm: float) -> np.ndarray:
    """(robots,) bool: robots that came within ``within_mm`` (centre to centre) of another
    tracked robot at some sample: their motion may have been pushed or blocked."""
    x, y = tracks.x_mm, tracks.y_mm
    if x.shape[1] < 2 or x.shape[0] == 0:
        return np.zeros(x.shape[1], bool)
    dx = x[:, :, None] - x[:, None, :]
    dy = y[:, :, None] - y[:, None, :]
    close = np.nan_to_num(np.hypot(dx, dy), nan=np.inf) < within_mm
    close[:, np.arange(x.shape[1]), np.arange(x.shape[1])] = False
    return close.any(axis=(0, 2))


def near_walls(tracks: Tracks, half_width_mm: float, half_height_mm: float, within_mm: float):
    """(robots,) bool: robots whose centre came within ``within_mm`` of a wall of the arena
    (centred at the origin, ``half_width_mm`` by ``half_height_mm``) at some sample."""
    with np.errstate(invalid="ignore"):
        gap_x = half_width_mm - np.abs(tracks.x_mm)
        gap_y = half_height_mm - np.abs(tracks.y_mm)
        close = (gap_x < within_mm) | (gap_y < within_mm)
    return close.any(axis=0)


def travel_direction(tracks: Tracks) -> np.ndarray:
    """(robots,) direction of the fitted velocity, rad."""
    vx, vy = velocity(tracks)
    return np.arctan2(vy, vx)


def mean_heading(tracks: Tracks) -> np.ndarray:
    """(robots,) circular mean of the heading over the sightings, rad (NaN: never seen)."""
    return np.arctan2(column_mean(np.sin(tracks.theta_rad)), column_mean(np.cos(tracks.theta_rad)))


@dataclass(frozen=True)
class CircleFit:
    """A circle through each robot's path: centre (mm), radius (mm) and the angular rate of
    the robot about that centre (rad/s); NaN where the fit is not possible."""

    cx_mm: np.ndarray
    cy_mm: np.ndarray
    radius_mm: np.ndarray
    rate_rad_s: np.ndarray


def circle_fit(tracks: Tracks) -> CircleFit:
    """The algebraic (Kasa) circle fit of every robot's path, solved robot by robot at once."""
    x, y = tracks.x_mm, tracks.y_mm
    valid = ~np.isnan(x)
    n = valid.sum(axis=0)
    # Centre the data per robot for conditioning, then solve x^2+y^2 = 2a x + 2b y + c.
    mx, my = column_mean(x), column_mean(y)
    u = np.where(valid, x - mx, 0.0)
    v = np.where(valid, y - my, 0.0)
    one = valid.astype(float)
    basis = np.stack([2 * u, 2 * v, one], axis=-1)  # (samples, robots, 3)
    target = u * u + v * v
    normal = np.einsum("sri,srj->rij", basis, basis)
    rhs = np.einsum("sri,sr->ri", basis, target)
    ok = (n >= MIN_SAMPLES) & (np.abs(np.linalg.det(normal)) > 1e-9)
    solution = np.full((x.shape[1], 3), np.nan)
    if ok.any():
        solution[ok] = np.linalg.solve(normal[ok], rhs[ok][..., None])[..., 0]
    a, b, c = solution.T
    radius = np.sqrt(np.maximum(c + a * a + b * b, 0.0))
    angle = np.arctan2(v - b, u - a)
    about = Tracks(tracks.ids, tracks.t_s, x, y, np.where(valid, angle, np.nan))
    rate = heading_rate(about)
    return CircleFit(mx + a, my + b, np.where(ok, radius, np.nan), np.where(ok, rate, np.nan))


def _first_seen(seen: np.ndarray) -> np.ndarray:
    return np.argmax(seen, axis=0) if seen.size else np.zeros(seen.shape[1], np.int64)


def _last_seen(seen: np.ndarray) -> np.ndarray:
    if not seen.size:
        return np.zeros(seen.shape[1], np.int64)
    return seen.shape[0] - 1 - np.argmax(seen[::-1], axis=0)

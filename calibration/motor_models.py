"""Per-robot motor response curves fitted from measured motions, and the values they choose.

Every array is (steps, robots) for the measured points or (robots,) for a fit, so all robots
are fitted at once. A pivot side is a line, rate (deg/s) = a + b * value, fitted to the
points where the robot pivoted cleanly; the straight pair is two planes over (left, right):
speed (mm/s) = g0 + gl * left + gr * right and heading rate (deg/s) = d0 + dl * left +
dr * right, fitted where both motors drove it forward. Weights focus a fit near the values
being refined (a local line through a curve that bends). Values for targets come from the
fits; whole motor values are chosen by the predicted error, and a target the measured range
cannot reach within ``reach`` motor units is refused for that robot, never extrapolated far.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calibration.columns import column_max, column_mean, column_median, column_min

MOVING_DEG_S = 2.0  # a pivot slower than this did not move
STRAIGHT_MM_S = 1.0  # a straight drive slower than this did not move
PIVOTING_DEG_S = 15.0  # a "straight" drive turning faster than this ran on one motor
CIRCLE_AGREEMENT = 0.15  # heading rate and circle-fit rate agree within this share (+2 deg/s)
PIVOT_RADIUS_MM = (5.0, 40.0)  # a clean pivot's path radius about its leg
REACH = 6.0  # motor units past the measured range a target may lie
WEIGHT_SCALE = 8.0  # motor units at which a refining point counts half
PROBE_SPLIT = 3.0  # units of imbalance a probing straight pair gets
PROBE_STEP = 4.0  # units a probe moves the mean value when the speed's slope is unknown
TUKEY_C = 4.685  # Tukey's biweight constant (95% efficiency for normal residuals)
SPEED_NOISE_MM_S = 0.05  # the smallest residual scale a straight fit assumes
DRIFT_NOISE_DEG_S = 0.05


@dataclass(frozen=True)
class PivotCurve:
    """rate = intercept + slope * value (deg/s) per robot, from ``points`` pivots that spanned
    ``low``..``high``; NaN where it could not be fitted."""

    slope: np.ndarray
    intercept: np.ndarray
    points: np.ndarray
    low: np.ndarray
    high: np.ndarray

    def rate(self, value: np.ndarray) -> np.ndarray:
        """Predicted pivot rate (deg/s) at ``value``."""
        return self.intercept + self.slope * value

    def value_for(self, rate_deg_s: float) -> np.ndarray:
        """The (real) value giving ``rate_deg_s``; NaN where the curve cannot say."""
        ok = (self.points >= 2) & (self.slope > 0)
        return np.where(ok, (rate_deg_s - self.intercept) / np.where(ok, self.slope, 1), np.nan)


@dataclass(frozen=True)
class StraightCurve:
    """speed = g[0] + g[1] left + g[2] right (mm/s) and heading rate = d[0] + d[1] left +
    d[2] right (deg/s) per robot, arrays (robots, 3); NaN where not fitted."""

    speed: np.ndarray
    drift: np.ndarray
    points: np.ndarray
    low: np.ndarray  # (robots, 2): the lowest left and right values measured moving
    high: np.ndarray

    def predict(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predicted speed (mm/s) and heading rate (deg/s) at (left, right)."""
        basis = (np.ones_like(left, dtype=float), left, right)
        speed = sum(c * b for c, b in zip(self.speed.T, basis, strict=True))
        drift = sum(c * b for c, b in zip(self.drift.T, basis, strict=True))
        return speed, drift

    def values_for(self, speed_mm_s: float) -> tuple[np.ndarray, np.ndarray]:
        """The (real) pair giving ``speed_mm_s`` with no heading drift; NaN where singular."""
        a = np.stack(
            [self.speed[:, 1:], self.drift[:, 1:]], axis=1
        )  # (robots, 2 equations, 2 values)
        b = np.stack([speed_mm_s - self.speed[:, 0], -self.drift[:, 0]], axis=1)
        det = np.linalg.det(np.nan_to_num(a))
        ok = (self.points >= 3) & np.isfinite(a).all(axis=(1, 2)) & (np.abs(det) > 1e-9)
        out = np.full((a.shape[0], 2), np.nan)
        if ok.any():
            out[ok] = np.linalg.solve(a[ok], b[ok][..., None])[..., 0]
        return out[:, 0], out[:, 1]


# ----- which measured points count ----------------------------------------------------------
def clean_pivots(rate: np.ndarray, circle: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """(steps, robots) bool: pivots that moved, whose heading rate and circle fit agree and
    whose path circles a leg (a pushed or stuck robot fails one of these)."""
    agree = np.abs(circle - rate) <= CIRCLE_AGREEMENT * np.abs(rate) + 2.0
    leg = (radius >= PIVOT_RADIUS_MM[0]) & (radius <= PIVOT_RADIUS_MM[1])
    return (np.nan_to_num(rate) > MOVING_DEG_S) & agree & leg


def clean_straights(speed: np.ndarray, drift: np.ndarray) -> np.ndarray:
    """(steps, robots) bool: drives on both motors (moving, not pivoting)."""
    moving = np.nan_to_num(speed) > STRAIGHT_MM_S
    return moving & (np.abs(np.nan_to_num(drift, nan=np.inf)) < PIVOTING_DEG_S)


# ----- fitting ---------------------------------------------------------------------------
def proximity(values: np.ndarray, centre: np.ndarray | None) -> np.ndarray:
    """Weights (steps, robots) of points by their distance (motor units) from ``centre``
    (robots,) or (robots, k); 1 everywhere without a centre."""
    if centre is None:
        return np.ones(values.shape[:2])
    distance = np.abs(values - centre[None])
    if distance.ndim == 3:
        distance = np.sqrt((distance**2).sum(axis=-1))
    return 1.0 / (1.0 + (np.nan_to_num(distance, nan=1e6) / WEIGHT_SCALE) ** 2)


def fit_pivot(
    values: np.ndarray,
    rate: np.ndarray,
    use: np.ndarray,
    centre: np.ndarray | None = None,
    quality: np.ndarray | None = None,
) -> PivotCurve:
    """Weighted line through each robot's pivots ``use`` (steps, robots) near ``centre``;
    ``quality`` (steps, 1 or robots) scales each point's weight (a longer look counts more)."""
    w = np.where(use, proximity(values, centre) * _quality(quality, values.shape), 0.0)
    x, y = np.nan_to_num(values), np.nan_to_num(rate)
    sw = w.sum(axis=0)
    safe = np.where(sw > 0, sw, 1.0)
    mx, my = (w * x).sum(axis=0) / safe, (w * y).sum(axis=0) / safe
    sxx = (w * (x - mx) ** 2).sum(axis=0)
    slope = (w * (x - mx) * (y - my)).sum(axis=0) / np.where(sxx > 1e-12, sxx, np.nan)
    distinct = _distinct_values(values, use)
    slope = np.where(distinct >= 2, slope, np.nan)
    masked = np.where(use, values, np.nan)
    low, high = column_min(masked), column_max(masked)
    return PivotCurve(slope, my - slope * mx, distinct, low, high)


def fit_straight(
    left: np.ndarray,
    right: np.ndarray,
    speed: np.ndarray,
    drift: np.ndarray,
    use: np.ndarray,
    centre: np.ndarray | None = None,
    quality: np.ndarray | None = None,
) -> StraightCurve:
    """Weighted planes through each robot's straight drives ``use`` near ``centre``
    (robots, 2); ``quality`` as for ``fit_pivot``. Each plane is refitted twice with
    Tukey's biweight on its residuals, so one disturbed drive does not tilt it."""
    pairs = np.stack([left, right], axis=-1)
    w = np.where(use, proximity(pairs, centre) * _quality(quality, left.shape), 0.0)
    basis = np.stack([np.ones_like(left), np.nan_to_num(left), np.nan_to_num(right)], axis=-1)
    speed_plane, ok_speed = _robust_plane(basis, np.nan_to_num(speed), w, SPEED_NOISE_MM_S)
    drift_plane, ok_drift = _robust_plane(basis, np.nan_to_num(drift), w, DRIFT_NOISE_DEG_S)
    ok = ok_speed & ok_drift
    points = use.sum(axis=0)
    masked = np.where(use[..., None], pairs, np.nan)
    low, high = column_min(masked), column_max(masked)
    return StraightCurve(speed_plane, drift_plane, np.where(ok, points, 0), low, high)


def _plane(basis: np.ndarray, target: np.ndarray, w: np.ndarray):
    """Weighted least squares (robots, 3) of target (steps, robots) on basis (steps, robots, 3)."""
    normal = np.einsum("sr,sri,srj->rij", w, basis, basis)
    ok = np.abs(np.linalg.det(normal)) > 1e-6
    rhs = np.einsum("sr,sri,sr->ri", w, basis, target)
    solution = np.full((target.shape[1], 3), np.nan)
    if ok.any():
        solution[ok] = np.linalg.solve(normal[ok], rhs[ok][..., None])[..., 0]
    return solution, ok


def _robust_plane(basis, target, w, noise: float, passes: int = 2):
    """``_plane`` reweighted by Tukey's biweight of the residuals (scale: their weighted
    median absolute deviation, at least ``noise``)."""
    solution, ok = _plane(basis, target, w)
    for _ in range(passes):
        residual = target - np.einsum("sri,ri->sr", basis, np.nan_to_num(solution))
        deviation = np.where(w > 0, np.abs(residual), np.nan)
        with np.errstate(all="ignore"):
            scale = np.fmax(1.4826 * column_median(deviation), noise)
        u = residual / (TUKEY_C * scale)
        robust = np.where(np.abs(u) < 1, (1 - u**2) ** 2, 0.0)
        refit, ok_refit = _plane(basis, target, w * robust)
        keep = ok_refit[:, None]
        solution = np.where(keep, refit, solution)
        ok = ok & ok_refit | ok
    return solution, ok


def _quality(quality: np.ndarray | None, shape: tuple[int, ...]) -> np.ndarray:
    return np.ones(shape) if quality is None else np.broadcast_to(quality, shape)


def probe_pivot(
    values: np.ndarray, rate: np.ndarray, use: np.ndarray, target_deg_s: float
) -> np.ndarray:
    """A value (robots,) to measure next where fewer than two clean pivots give no line:
    ``PROBE_STEP`` units from the pivots seen towards the target; NaN without any."""
    with np.errstate(all="ignore"):
        seen_value = column_mean(np.where(use, values, np.nan))
        seen_rate = column_mean(np.where(use, rate, np.nan))
    return np.rint(seen_value + np.sign(target_deg_s - seen_rate) * PROBE_STEP)


def probe_straight(
    left: np.ndarray, right: np.ndarray, speed: np.ndarray, use: np.ndarray, target_mm_s: float
) -> np.ndarray:
    """A pair (robots, 2) to measure next where no plane can be fitted yet: the mean value
    a line of speed against the pair's mean predicts for ``target_mm_s`` (with drives at
    one mean only, ``PROBE_STEP`` units from it towards the target), split by a few units
    of imbalance opposite to the points' own (so the next fit sees both sides); NaN for a
    robot without any drive."""
    mean = np.where(use, (left + right) / 2, np.nan)
    line = fit_pivot(mean, np.where(use, speed, np.nan), use)
    middle = line.value_for(target_mm_s)
    with np.errstate(all="ignore"):
        seen_mean = column_mean(mean)
        seen_speed = column_mean(np.where(use, speed, np.nan))
    step = np.sign(target_mm_s - seen_speed) * PROBE_STEP
    middle = np.where(np.isfinite(middle), middle, seen_mean + step)
    with np.errstate(all="ignore"):
        imbalance = column_mean(np.where(use, left - right, np.nan))
    split = np.where(np.nan_to_num(imbalance) > 0, -PROBE_SPLIT, PROBE_SPLIT)
    return np.rint(np.stack([middle + split, middle - split], axis=1))


# ----- choosing whole values -----------------------------------------------------------------
@dataclass(frozen=True)
class Choice:
    """Chosen whole motor values (robots,) or (robots, 2), whether each robot reaches its
    target with them, and the predicted figures at those values."""

    values: np.ndarray
    reachable: np.ndarray
    predicted: np.ndarray  # pivot: deg/s; straight: (robots, 2) mm/s and deg/s


def choose_pivot(
    curve: PivotCurve, target_deg_s: float, limit: int, reach: float = REACH
) -> Choice:
    """The whole value nearest the one giving ``target_deg_s``. It is ``reachable`` when
    that value lies within ``REACH`` units of the measured range and ``limit``; otherwise
    the value is the nearest one inside that box (a step towards the target to measure
    next), NaN where the curve says nothing."""
    real = curve.value_for(target_deg_s)
    low, high = _box(curve.low, curve.high, limit, reach)
    value = np.rint(np.clip(real, low, high))
    reachable = np.isfinite(real) & (real >= low - 0.5) & (real <= high + 0.5)
    return Choice(value, reachable, curve.rate(value))


def choose_straight(
    curve: StraightCurve,
    target_mm_s: float,
    limit: int,
    speed_tolerance: float,
    drift_tolerance_deg_10cm: float,
    working: tuple[np.ndarray, np.ndarray] | None = None,
    reach: float = REACH,
) -> Choice:
    """The whole pair near the real solution (the target speed with no drift) with the
    least predicted error: speed error over ``speed_tolerance`` (share) and drift over
    ``drift_tolerance_deg_10cm``, squared. Reachable and boxed as ``choose_pivot``, and
    kept inside each motor's ``working`` range (low, high), each (robots, 2): the values at
    which it was seen to move the robot (a motor outside its band does nothing)."""
    real = np.stack(curve.values_for(target_mm_s), axis=1)  # (robots, 2)
    low, high = _box(curve.low, curve.high, limit, reach)
    if working is not None:
        low = np.fmax(low, working[0])
        high = np.fmin(high, working[1])
    boxed = np.clip(real, low, high)
    steps = np.arange(-1, 3)
    cand_l = np.floor(boxed[:, 0])[:, None, None] + steps[None, :, None]  # (robots, 4, 1)
    cand_r = np.floor(boxed[:, 1])[:, None, None] + steps[None, None, :]  # (robots, 1, 4)
    cand_l, cand_r = np.broadcast_arrays(cand_l, cand_r)
    speed, drift = _predict_grid(curve, cand_l, cand_r)
    with np.errstate(all="ignore"):
        drift_10cm = drift / speed * 100.0
        cost = ((speed - target_mm_s) / (speed_tolerance * target_mm_s)) ** 2 + (
            drift_10cm / drift_tolerance_deg_10cm
        ) ** 2
    inside = (cand_l >= low[:, None, None, 0]) & (cand_l <= high[:, None, None, 0])
    inside &= (cand_r >= low[:, None, None, 1]) & (cand_r <= high[:, None, None, 1])
    cost = np.where(inside & np.isfinite(cost), cost, np.inf).reshape(len(real), -1)
    best = np.argmin(cost, axis=1)
    pick = lambda a: a.reshape(len(real), -1)[np.arange(len(real)), best]  # noqa: E731
    found = np.isfinite(cost.min(axis=1))
    values = np.where(found[:, None], np.stack([pick(cand_l), pick(cand_r)], axis=1), np.nan)
    reachable = found & np.isfinite(real).all(axis=1)
    reachable &= ((real >= low - 0.5) & (real <= high + 0.5)).all(axis=1)
    speed, drift = curve.predict(values[:, 0], values[:, 1])
    return Choice(values, reachable, np.stack([speed, drift], axis=1))


def _box(
    low: np.ndarray, high: np.ndarray, limit: int, reach: float = REACH
) -> tuple[np.ndarray, np.ndarray]:
    """The values a choice may take: ``reach`` past the measured range, within 1..limit."""
    return np.clip(low - reach, 1, limit), np.clip(high + reach, 1, limit)


def _predict_grid(curve: StraightCurve, left: np.ndarray, right: np.ndarray):
    g, d = curve.speed, curve.drift
    speed = g[:, 0, None, None] + g[:, 1, None, None] * left + g[:, 2, None, None] * right
    drift = d[:, 0, None, None] + d[:, 1, None, None] * left + d[:, 2, None, None] * right
    return speed, drift


def _distinct_values(values: np.ndarray, use: np.ndarray) -> np.ndarray:
    """(robots,) how many different values among each robot's points ``use``."""
    masked = np.where(use, np.rint(np.nan_to_num(values)), np.nan)
    ordered = np.sort(masked, axis=0)
    new = np.ones(ordered.shape, bool)
    new[1:] = ordered[1:] != ordered[:-1]
    return (new & ~np.isnan(ordered)).sum(axis=0)

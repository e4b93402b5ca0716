"""The swarm's results, real against the ensemble: successes and their times, convergence of
the true field at the robots, and the final positions (Wasserstein rank test).

Success (either run, the same rule): a robot has succeeded from the first grid time at which
its state declares success (``MatchContext.success_state``) or it has stayed within the
success radius of the field's minimum for ``still_s`` while moving at most ``still_mm`` of
path (unknown poses break the stay). Times to first and half success are the first and the
ceil(robots / 2)-th smallest success time (inf when not reached). Real figures are placed in
the ensemble's distribution as a mid-rank percentile.

The successes are tested as a whole by their curve, the number of robots succeeded at each
grid time: the real curve is pooled with the N simulated ones, each curve's statistic is its
mean (over time) absolute difference to the other N curves (robots), and the p-value is the
share of the N + 1 statistics at least as large as the real one's (a rank test, as the final
positions' Wasserstein test). A swarm with no success where the simulated ones succeed, or
one that succeeds much later or sooner, lies far from every simulated curve.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from station.procedures.matching.align import Aligned, Track
from station.procedures.matching.context import FieldFunction, MatchContext, MatchSettings
from station.procedures.matching.stats import (
    least_p_test,
    nan_quantiles,
    percentile_of,
    pool_p_values,
    sum_abs_differences,
)
from station.procedures.matching.wasserstein import WassersteinTest, rank_test

BAND = (0.1, 0.9)


@dataclass(frozen=True)
class SuccessFigures:
    """Per run (runs,): robots succeeded by the end, time to first and to half success (s)."""

    count: np.ndarray
    first_s: np.ndarray
    half_s: np.ndarray


@dataclass(frozen=True)
class CurveTest:
    """The success curves' rank test (module docstring): the real curve's mean distance to the
    N simulated ones and each simulated curve's to the other N of the pool (robots)."""

    real: float
    baseline: np.ndarray  # (N,)
    p_value: float


@dataclass(frozen=True)
class Successes:
    """Successes of the real run against the ensemble (percentiles 0..100)."""

    real: SuccessFigures  # one run
    sim: SuccessFigures  # N runs
    real_times_s: np.ndarray  # (robots,) each real robot's success time (inf: never)
    percentile_count: float
    percentile_first: float
    percentile_half: float
    test: CurveTest


@dataclass(frozen=True)
class Convergence:
    """The true field at the robots over time: swarm best (lowest) and mean, real and ensemble."""

    real_best: np.ndarray  # (samples,)
    real_mean: np.ndarray
    sim_best: np.ndarray  # (runs, samples)
    sim_mean: np.ndarray
    best_band: np.ndarray  # (3, samples): ensemble mean, 10th and 90th percentile of sim_best
    mean_band: np.ndarray
    share_best_in_band: float  # share of times the real best lies in the 10-90% band
    share_mean_in_band: float
    best_rmse: float  # real best against the ensemble's mean best (field units)
    mean_rmse: float


@dataclass(frozen=True)
class FinalPositions:
    """Each robot's last known position (mm) in the real run and every simulated run."""

    real_mm: np.ndarray  # (robots, 2)
    sim_mm: np.ndarray  # (runs, robots, 2)
    uid: np.ndarray  # the robots compared (known in every run)
    test: WassersteinTest


@dataclass(frozen=True)
class SwarmTest:
    """The final positions' and the successes' rank tests as one (``stats.least_p_test``):
    the real run's least p-value of the two, ranked among the pool's; the swarm disagrees on
    this one p-value, so two statistics cost no more false alarms than one."""

    final_p: float
    successes_p: float
    p_value: float


@dataclass(frozen=True)
class SwarmResult:
    """Successes, convergence, final positions and their joint test."""

    successes: Successes
    convergence: Convergence
    final: FinalPositions
    test: SwarmTest


def _window_sum(values: np.ndarray, window: int) -> np.ndarray:
    """Sum of the last ``window`` values up to each sample along axis 1 (inf before a full window)."""
    total = np.cumsum(values, axis=1)
    out = np.full(values.shape, np.inf)
    out[:, window:] = total[:, window:] - total[:, :-window]
    return out


def success_times(
    t_s: np.ndarray, track: Track, context: MatchContext, settings: MatchSettings, step_s: float
) -> np.ndarray:
    """Each run's and robot's first success time (s; inf: never), (runs, robots)."""
    mx, my = context.minimum_mm
    near = np.hypot(track.x_mm - mx, track.y_mm - my) <= context.success_radius_mm
    window = max(1, int(math.ceil(settings.still_s / step_s - 1e-9)))
    path = np.hypot(np.diff(track.x_mm, axis=1), np.diff(track.y_mm, axis=1))
    path = np.concatenate([np.zeros_like(path[:, :1]), path], axis=1)
    broken = ~near | np.isnan(path)  # away from the minimum or unknown: the stay restarts
    path[broken] = settings.still_mm + 1.0
    done = near & (_window_sum(path, window) <= settings.still_mm)
    if context.success_state is not None:
        done |= track.state == context.success_state
    first = np.argmax(done, axis=1)
    return np.where(done.any(axis=1), t_s[first], np.inf)


def success_figures(times: np.ndarray) -> SuccessFigures:
    """Count, first and half success per run from success times (runs, robots)."""
    ordered = np.sort(times, axis=1)
    half = max(1, math.ceil(times.shape[1] / 2))
    return SuccessFigures(
        count=np.isfinite(times).sum(axis=1),
        first_s=ordered[:, 0],
        half_s=ordered[:, half - 1],
    )


def success_curves(times: np.ndarray, t_s: np.ndarray) -> np.ndarray:
    """Robots succeeded by each grid time, (runs, samples), from success times (runs, robots)."""
    ordered = np.sort(times, axis=1)
    return np.stack([np.searchsorted(row, t_s, side="right") for row in ordered])


def curve_test(real_times: np.ndarray, sim_times: np.ndarray, t_s: np.ndarray) -> CurveTest:
    """The rank test of the real success curve (times (1, robots)) against the simulated ones
    (times (N, robots)) (module docstring)."""
    curves = success_curves(np.concatenate([real_times, sim_times]), t_s).astype(float)
    others = max(len(curves) - 1, 1)
    stats = sum_abs_differences(curves).mean(axis=1) / others
    p = float(pool_p_values(stats)[0])
    return CurveTest(real=float(stats[0]), baseline=stats[1:], p_value=p)


def compare_successes(
    aligned: Aligned, context: MatchContext, settings: MatchSettings
) -> Successes:
    """Real successes and times against the ensemble's distribution, and their curve's test."""
    step = aligned.step_s
    real_times = success_times(aligned.t_s, aligned.real, context, settings, step)
    sim_times = success_times(aligned.t_s, aligned.sim, context, settings, step)
    real = success_figures(real_times)
    sim = success_figures(sim_times)
    return Successes(
        real=real,
        sim=sim,
        real_times_s=real_times[0],
        percentile_count=percentile_of(float(real.count[0]), sim.count),
        percentile_first=percentile_of(float(real.first_s[0]), sim.first_s),
        percentile_half=percentile_of(float(real.half_s[0]), sim.half_s),
        test=curve_test(real_times, sim_times, aligned.t_s),
    )


def swarm_values(field: FieldFunction, track: Track) -> tuple[np.ndarray, np.ndarray]:
    """The true field's lowest and mean value over the known robots, (runs, samples)."""
    values = np.asarray(field(track.x_mm, track.y_mm), dtype=float)
    values = np.broadcast_to(values, track.x_mm.shape)
    known = ~np.isnan(values)
    count = known.sum(axis=2)
    best = np.fmin.reduce(values, axis=2)
    mean = np.divide(
        np.where(known, values, 0).sum(axis=2),
        count,
        out=np.full(count.shape, np.nan),
        where=count > 0,
    )
    return best, mean


def _band(values: np.ndarray) -> np.ndarray:
    """Ensemble mean and 10-90% quantiles over runs, (3, samples)."""
    mean = np.nanmean(values, axis=0) if np.isnan(values).any() else values.mean(axis=0)
    return np.vstack([mean[None], nan_quantiles(values, BAND)])


def _share_in(real: np.ndarray, band: np.ndarray) -> float:
    """Share of the known times where the real value lies within the band."""
    known = ~(np.isnan(real) | np.isnan(band[1]))
    if not known.any():
        return float("nan")
    inside = (real >= band[1] - 1e-12) & (real <= band[2] + 1e-12)
    return float(inside[known].mean())


def _rmse(real: np.ndarray, reference: np.ndarray) -> float:
    """Root mean square difference over the times both are known."""
    error = real - reference
    error = error[~np.isnan(error)]
    return float(np.sqrt(np.mean(np.square(error)))) if error.size else float("nan")


def compare_convergence(aligned: Aligned, field: FieldFunction) -> Convergence:
    """The swarm's best and mean true field over time, real against the ensemble band."""
    real_best, real_mean = swarm_values(field, aligned.real)
    sim_best, sim_mean = swarm_values(field, aligned.sim)
    best_band, mean_band = _band(sim_best), _band(sim_mean)
    return Convergence(
        real_best=real_best[0],
        real_mean=real_mean[0],
        sim_best=sim_best,
        sim_mean=sim_mean,
        best_band=best_band,
        mean_band=mean_band,
        share_best_in_band=_share_in(real_best[0], best_band),
        share_mean_in_band=_share_in(real_mean[0], mean_band),
        best_rmse=_rmse(real_best[0], best_band[0]),
        mean_rmse=_rmse(real_mean[0], mean_band[0]),
    )


def last_known(track: Track) -> np.ndarray:
    """Each run's and robot's last known position (runs, robots, 2); NaN if never known."""
    known = track.known
    samples = known.shape[1]
    index = samples - 1 - np.argmax(known[:, ::-1], axis=1)
    x = np.take_along_axis(track.x_mm, index[:, None], axis=1)[:, 0]
    y = np.take_along_axis(track.y_mm, index[:, None], axis=1)[:, 0]
    ever = known.any(axis=1)
    return np.where(ever[..., None], np.stack([x, y], axis=-1), np.nan)


def compare_final(aligned: Aligned) -> FinalPositions:
    """Final positions and the Wasserstein rank test over the robots known in every run."""
    real = last_known(aligned.real)[0]
    sim = last_known(aligned.sim)
    keep = ~np.isnan(real[:, 0]) & ~np.isnan(sim[..., 0]).any(axis=0)
    return FinalPositions(
        real_mm=real[keep],
        sim_mm=sim[:, keep],
        uid=aligned.uid[keep],
        test=rank_test(real[keep], sim[:, keep]),
    )


def compare_swarm(aligned: Aligned, context: MatchContext, settings: MatchSettings) -> SwarmResult:
    """Successes, convergence and final positions of the real run against the ensemble."""
    successes = compare_successes(aligned, context, settings)
    final = compare_final(aligned)
    return SwarmResult(
        successes=successes,
        convergence=compare_convergence(aligned, context.field),
        final=final,
        test=swarm_test(final.test, successes.test),
    )


def swarm_test(final: WassersteinTest, successes: CurveTest) -> SwarmTest:
    """The final positions' and the success curves' statistics as one rank test."""
    (final_p, successes_p), p = least_p_test(
        np.concatenate([[final.real_mm], final.baseline_mm]),
        np.concatenate([[successes.real], successes.baseline]),
    )
    return SwarmTest(final_p=float(final_p), successes_p=float(successes_p), p_value=p)

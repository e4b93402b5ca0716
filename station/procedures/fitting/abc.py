"""Sequential ABC: population Monte Carlo with a tolerance schedule (Beaumont et al. 2009).

Generation 0 draws a batch from the priors; each later generation draws a batch from the
previous particles (by weight), moved by a Gaussian kernel of twice their weighted
covariance. Every batch is simulated at once. The statistics are scaled by their spread
(median absolute deviation) in generation 0, and a draw's distance is the root mean square
of its scaled differences from the observed ones (a statistic missing in one of them counts
as ``MISSING`` spreads, missing in both as none). A generation keeps its draws within its
tolerance: the ``ACCEPT`` quantile of its distances, never above the previous generation's
(a generation with fewer than ``MIN_PARTICLES`` draws within it keeps its nearest ones).
Weights: prior over the kernel mixture of the previous particles (uniform priors: constant).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from station.procedures.fitting.priors import PARAMETERS, Parameter, draw_prior, inside_prior
from station.procedures.matching.stats import nan_median

GENERATIONS = 4
ACCEPT = 0.25  # share of a generation's batch kept (its tolerance: this quantile)
MIN_PARTICLES = 10  # particles a generation must keep for a kernel and weights to make sense
MISSING = 3.0  # scaled difference of a statistic one side lacks
SCALE_FLOOR = 0.01  # a statistic's spread is at least this share of its size (rounding aside)
REDRAWS = 50  # kernel draws outside the priors are redrawn at most this often


def min_budget(generations: int = GENERATIONS) -> int:
    """The fewest simulated runs the method needs: ``MIN_PARTICLES`` kept per generation."""
    return generations * int(np.ceil(MIN_PARTICLES / ACCEPT))


@dataclass(frozen=True)
class AbcResult:
    """The last generation's particles (particles, parameters) and normalised weights, every
    generation's tolerance and kept count, and the simulated runs spent."""

    particles: np.ndarray
    weights: np.ndarray
    tolerances: tuple[float, ...]
    kept: tuple[int, ...]
    simulated: int
    parameters: tuple[Parameter, ...]


def stat_scale(stats: np.ndarray) -> np.ndarray:
    """Each statistic's spread over the runs (statistics,): its median absolute deviation, at
    least ``SCALE_FLOOR`` of its median's size; inf where it does not vary (it then counts for
    nothing)."""
    median = nan_median(stats)
    mad = nan_median(np.abs(stats - median))
    floor = SCALE_FLOOR * np.abs(median)
    return np.where(np.isfinite(mad) & (mad > 0), np.fmax(mad, floor), np.inf)


def distances(stats: np.ndarray, observed: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Each run's distance (runs,) from the observed statistics, in spreads."""
    diff = (stats - observed[None]) / scale[None]
    one_missing = np.isnan(stats) ^ np.isnan(observed)[None]
    diff = np.where(one_missing & np.isfinite(scale)[None], MISSING, np.nan_to_num(diff))
    return np.sqrt(np.mean(diff**2, axis=1))


def weighted_cov(theta: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """The weighted covariance of particles (particles, parameters)."""
    mean = weights @ theta
    centred = theta - mean
    cov = (weights[:, None] * centred).T @ centred / max(1e-12, 1 - np.sum(weights**2))
    return cov + 1e-12 * np.eye(theta.shape[1])


def perturb(
    rng: np.random.Generator, particles: np.ndarray, weights: np.ndarray, count: int, cov, params
) -> np.ndarray:
    """``count`` draws from the particles by weight, each moved by N(0, cov), inside the priors."""
    chol = np.linalg.cholesky(cov)
    out = particles[rng.choice(len(particles), count, p=weights)]
    moved = out + rng.standard_normal(out.shape) @ chol.T
    for _ in range(REDRAWS):  # redraw the few that left the priors' support
        outside = ~inside_prior(moved, params)
        if not outside.any():
            break
        base = particles[rng.choice(len(particles), outside.sum(), p=weights)]
        moved[outside] = base + rng.standard_normal(base.shape) @ chol.T
    return np.where(inside_prior(moved, params)[:, None], moved, out)


def kernel_weights(theta, previous, prev_weights, cov) -> np.ndarray:
    """Importance weights of new particles: (uniform) prior over the kernel mixture."""
    inverse = np.linalg.inv(cov)
    diff = theta[:, None, :] - previous[None, :, :]
    density = np.exp(-0.5 * np.einsum("npi,ij,npj->np", diff, inverse, diff)) @ prev_weights
    weights = 1.0 / np.maximum(density, 1e-300)
    return weights / weights.sum()


def abc_pmc(
    simulate: Callable[[np.ndarray, int], np.ndarray],
    observed: np.ndarray | Callable[[], np.ndarray],
    budget: int,
    rng: np.random.Generator,
    *,
    parameters: tuple[Parameter, ...] = PARAMETERS,
    generations: int = GENERATIONS,
) -> AbcResult:
    """The posterior's particles from ``budget`` simulated runs: ``simulate(theta, generation)``
    gives the statistics (draws, statistics) of a batch of draws (draws, parameters);
    ``observed``: the observed statistics, or a function giving them once generation 0 has
    run (whose runs may define a statistic, such as an envelope)."""
    if budget < min_budget(generations):
        raise ValueError(f"budget {budget}: at least {min_budget(generations)} simulated runs")
    batch = budget // generations
    keep = max(MIN_PARTICLES, int(np.ceil(ACCEPT * batch)))
    theta = draw_prior(rng, batch, parameters)
    stats = simulate(theta, 0)
    if callable(observed):
        observed = observed()
    scale = stat_scale(stats)
    distance = distances(stats, observed, scale)
    tolerance = float(np.sort(distance)[keep - 1])
    chosen = distance <= tolerance
    particles, weights = theta[chosen], np.full(chosen.sum(), 1.0 / chosen.sum())
    tolerances, kept = [tolerance], [int(chosen.sum())]
    for generation in range(1, generations):
        cov = 2.0 * weighted_cov(particles, weights)
        theta = perturb(rng, particles, weights, batch, cov, parameters)
        distance = distances(simulate(theta, generation), observed, scale)
        tolerance = min(tolerance, float(np.sort(distance)[keep - 1]))
        chosen = distance <= tolerance
        if chosen.sum() < MIN_PARTICLES:  # no better draws: the schedule stops shrinking
            chosen = np.zeros(batch, bool)
            chosen[np.argsort(distance, kind="stable")[:MIN_PARTICLES]] = True
            tolerance = float(distance[chosen].max())
        weights = kernel_weights(theta[chosen], particles, weights, cov)
        particles = theta[chosen]
        tolerances.append(tolerance)
        kept.append(int(chosen.sum()))
    return AbcResult(
        particles, weights, tuple(tolerances), tuple(kept), batch * generations, parameters
    )


def weighted_quantiles(values: np.ndarray, weights: np.ndarray, qs) -> np.ndarray:
    """Quantiles (qs,) of weighted samples (n,), linear in the cumulative weight."""
    order = np.argsort(values, kind="stable")
    v, w = values[order], weights[order]
    cumulative = (np.cumsum(w) - 0.5 * w) / w.sum()
    return np.interp(np.asarray(qs, float), cumulative, v)

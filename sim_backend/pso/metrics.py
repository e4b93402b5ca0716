"""The study's metrics, all on the true (noise-free) function: accuracy, distance, success.

Per run: accuracy |f(final best) - 0|, the final best's distance to the optimum, and for
Rastrigin the region it ended in (the optimum's basin, the first or second ring of local
minima, or farther). Per scenario: max/mean/min accuracy, the thesis's consistency
sqrt(sum (acc - mean)^2) beside the standard deviation, and success shares.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from sim_backend.pso.functions import Problem, rastrigin_axis_minima

REGION_NAMES = ("basin", "first_ring", "second_ring", "farther")


@dataclass(frozen=True)
class RunMetrics:
    """Per-run metrics of a batch of runs."""

    accuracy: np.ndarray  # (runs,) true fitness of the final best (optimum value is 0)
    distance: np.ndarray  # (runs,) distance of the final best to the optimum, search units
    region: np.ndarray | None  # (runs,) index into REGION_NAMES (Rastrigin only)


@dataclass(frozen=True)
class ScenarioSummary:
    """Accuracy, consistency and success of one scenario over its runs."""

    acc_max: float
    acc_mean: float
    acc_min: float
    consistency: float
    acc_std: float
    success_radius: float  # share of runs within the radius-like tolerance
    success_diameter: float  # share of runs within the diameter-like tolerance
    region_shares: dict[str, float] | None  # Rastrigin: share of runs per region


def run_metrics(problem: Problem, final_best: np.ndarray) -> RunMetrics:
    """Accuracy, distance and (for Rastrigin) region of each run's final best."""
    accuracy = np.abs(problem.evaluate(final_best))
    distance = np.linalg.norm(final_best - problem.optimum, axis=-1)
    region = rastrigin_region(problem, final_best) if problem.function == "rastrigin" else None
    return RunMetrics(accuracy=accuracy, distance=distance, region=region)


@lru_cache(maxsize=16)
def _axis_basin_boundaries(phase: float, half_range: float) -> np.ndarray:
    """Sorted positions (function units) of one axis's local maxima: the basin boundaries."""
    _, maxima = rastrigin_axis_minima(phase, half_range)
    return maxima


def rastrigin_region(problem: Problem, positions: np.ndarray) -> np.ndarray:
    """Which region each position lies in: the optimum's basin, first ring, second ring, farther.

    Rastrigin is separable, so a position's basin is fixed per axis by the local maxima
    between minima; a basin k steps from the centre on one axis and none on the others is the
    first ring, one step on two axes the second ring (the next-best minima, by the formula).
    """
    units = positions / problem.scale
    half_range = float(np.max(np.abs(problem.upper / problem.scale))) + 10.0 / problem.phase
    boundaries = _axis_basin_boundaries(problem.phase, half_range)
    centre = np.searchsorted(boundaries, 0.0)
    steps = np.abs(np.searchsorted(boundaries, units) - centre)  # (..., d)
    total, largest = steps.sum(axis=-1), steps.max(axis=-1)
    region = np.full(total.shape, 3)
    region[total == 0] = 0
    region[total == 1] = 1
    region[(total == 2) & (largest == 1)] = 2
    return region


def summarise(problem: Problem, metrics: RunMetrics) -> ScenarioSummary:
    """The scenario-level figures of the spec from its runs' metrics."""
    acc = metrics.accuracy
    mean = float(acc.mean())
    radius, diameter = problem.success_radii
    shares = None
    if metrics.region is not None:
        shares = {name: float(np.mean(metrics.region == k)) for k, name in enumerate(REGION_NAMES)}
    return ScenarioSummary(
        acc_max=float(acc.max()),
        acc_mean=mean,
        acc_min=float(acc.min()),
        consistency=float(np.sqrt(np.sum((acc - mean) ** 2))),
        acc_std=float(acc.std()),
        success_radius=float(np.mean(metrics.distance <= radius)),
        success_diameter=float(np.mean(metrics.distance <= diameter)),
        region_shares=shares,
    )

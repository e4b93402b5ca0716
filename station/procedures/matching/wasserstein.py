"""The 2-D Wasserstein (earth mover's) distance between equal-size point sets, and a rank test.

For two sets of n points with equal weights, W1 is the least mean Euclidean distance over
one-to-one pairings (mm), found exactly by linear assignment (scipy's Hungarian-type solver).
The test pools the real set with the N simulated ones: each set's statistic is its mean W1
to the other N sets, and the p-value is the share of the N + 1 statistics at least as large
as the real one's, (1 + #{sim: s_sim >= s_real}) / (N + 1); exchangeable sets give a p-value
that is uniform on {1, 2, ..., N + 1} / (N + 1) (ties make it larger).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

PAIR_CHUNK_BYTES = 64 * 2**20  # cost matrices built at once


def wasserstein(a: np.ndarray, b: np.ndarray) -> float:
    """W1 between two point sets (n, 2) of equal size with equal weights (same unit as the points)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape or a.ndim != 2:
        raise ValueError(f"need two (n, d) sets of one shape, got {a.shape} and {b.shape}")
    if len(a) == 0:
        return 0.0
    cost = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].mean())


def pairwise_wasserstein(sets: np.ndarray) -> np.ndarray:
    """W1 between every two of M sets (M, n, 2): a symmetric (M, M) matrix, zero diagonal."""
    sets = np.asarray(sets, dtype=float)
    m, n = sets.shape[:2]
    first, second = np.triu_indices(m, k=1)
    out = np.zeros((m, m))
    if n == 0 or first.size == 0:
        return out
    chunk = max(1, PAIR_CHUNK_BYTES // (8 * n * n))
    values = np.empty(first.size)
    for begin in range(0, first.size, chunk):
        i, j = first[begin : begin + chunk], second[begin : begin + chunk]
        costs = np.linalg.norm(sets[i][:, :, None, :] - sets[j][:, None, :, :], axis=-1)
        values[begin : begin + chunk] = [cost[linear_sum_assignment(cost)].mean() for cost in costs]
    out[first, second] = values
    out[second, first] = values
    return out


@dataclass(frozen=True)
class WassersteinTest:
    """The real set's mean W1 to the simulated sets against each simulated set's (mm)."""

    real_mm: float  # mean W1 of the real set to the N simulated sets
    baseline_mm: np.ndarray  # (N,) each simulated set's mean W1 to the other N sets of the pool
    p_value: float


def rank_test(real: np.ndarray, sims: np.ndarray) -> WassersteinTest:
    """Does the real set (n, 2) look like one of the simulated sets (N, n, 2)? (module docstring)"""
    pool = np.concatenate([np.asarray(real, dtype=float)[None], np.asarray(sims, dtype=float)])
    distances = pairwise_wasserstein(pool)
    others = len(pool) - 1
    stats = distances.sum(axis=1) / max(others, 1)
    p = float(np.sum(stats >= stats[0] - 1e-12 * max(1.0, stats[0])) / len(pool))
    return WassersteinTest(real_mm=float(stats[0]), baseline_mm=stats[1:], p_value=p)

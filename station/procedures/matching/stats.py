"""Order statistics over the ensemble's runs, fast and NaN-aware, and ranks against an ensemble.

numpy's nan-quantiles fall back to slow paths on (runs, samples, robots) arrays; sorting
once along the runs axis and reading order statistics is an order of magnitude faster.
"""

from __future__ import annotations

import numpy as np


def nan_quantiles(values: np.ndarray, qs: tuple[float, ...] | list[float]) -> np.ndarray:
    """Quantiles along axis 0, ignoring NaN (numpy's 'linear' method); shape (len(qs), ...).
    NaN where a column holds no number."""
    ordered = np.sort(values, axis=0)  # NaN sort last
    count = np.sum(~np.isnan(values), axis=0)
    out = np.empty((len(qs), *values.shape[1:]))
    top = np.maximum(count - 1, 0)
    for k, q in enumerate(qs):
        position = q * top
        low = np.floor(position).astype(np.intp)
        high = np.minimum(low + 1, top)
        frac = position - low
        a = np.take_along_axis(ordered, low[None], axis=0)[0]
        b = np.take_along_axis(ordered, high[None], axis=0)[0]
        out[k] = np.where(count > 0, a + frac * (b - a), np.nan)
    return out


def nan_median(values: np.ndarray) -> np.ndarray:
    """The median along axis 0, ignoring NaN (NaN where a column holds no number)."""
    return nan_quantiles(values, (0.5,))[0]


def percentile_of(value: np.ndarray | float, ensemble: np.ndarray) -> np.ndarray | float:
    """Where ``value`` lies among the ensemble's values along axis 0, 0..100 (mid-rank: ties
    count half; inf allowed, NaN members ignored). ``value`` has the shape of ensemble[0]."""
    ensemble = np.asarray(ensemble, dtype=float)
    value = np.asarray(value, dtype=float)
    known = ~np.isnan(ensemble)
    below = np.sum(known & (ensemble < value), axis=0)
    ties = np.sum(known & (ensemble == value), axis=0)
    count = known.sum(axis=0)
    out = np.divide(
        100.0 * (below + 0.5 * ties), count, out=np.full(np.shape(count), np.nan), where=count > 0
    )
    out = np.where(np.isnan(value), np.nan, out)
    return float(out) if out.ndim == 0 else out


def group_medians(groups: np.ndarray, values: np.ndarray, n_groups: int) -> np.ndarray:
    """The median of ``values`` per group label 0..n_groups-1 (NaN for an empty group)."""
    order = np.lexsort((values, groups))
    values, groups = values[order], groups[order]
    counts = np.bincount(groups, minlength=n_groups)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    low = starts + (counts - 1) // 2
    high = starts + counts // 2
    safe = counts > 0
    out = np.full(n_groups, np.nan)
    out[safe] = 0.5 * (values[low[safe]] + values[high[safe]])
    return out


def pool_p_values(stats: np.ndarray) -> np.ndarray:
    """Each pool member's rank p-value (M,) from a statistic per member (M,), larger meaning
    farther from the rest: the share of the pool at least as large (itself included), so an
    exchangeable member's p-value is uniform on {1, ..., M} / M (ties make it larger)."""
    stats = np.asarray(stats, dtype=float)
    tolerance = 1e-12 * np.maximum(1.0, np.abs(stats))
    at_least = stats[None, :] >= stats[:, None] - tolerance[:, None]
    return at_least.sum(axis=1) / len(stats)


def least_p_test(*stats: np.ndarray) -> tuple[np.ndarray, float]:
    """Several statistics of one pool (each (M,), member 0 the real one) as one rank test:
    each member's least p-value over the statistics, and the share of the pool whose least
    p-value is at most member 0's (Tippett's combination, ranked again, so the test's size
    is that of one rank test whatever the number of statistics). Returns member 0's p-value
    per statistic and the combined p-value."""
    p = np.stack([pool_p_values(s) for s in stats])  # (statistics, M)
    least = p.min(axis=0)
    return p[:, 0], float(np.mean(least <= least[0] * (1 + 1e-12)))


def sum_abs_differences(values: np.ndarray) -> np.ndarray:
    """For every row i along axis 0: sum_j |values[i] - values[j]| (same shape as ``values``),
    by sorting along axis 0 (no pairwise array)."""
    order = np.argsort(values, axis=0, kind="stable")
    ordered = np.take_along_axis(values, order, axis=0)
    m = len(values)
    rank = np.arange(m).reshape((m,) + (1,) * (values.ndim - 1))
    before = np.cumsum(ordered, axis=0) - ordered  # sum of the smaller values
    after = ordered.sum(axis=0) - before - ordered  # sum of the larger values
    total = rank * ordered - before + after - (m - 1 - rank) * ordered
    out = np.empty_like(total)
    np.put_along_axis(out, order, total, axis=0)
    return out

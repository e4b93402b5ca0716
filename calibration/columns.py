"""Per-robot statistics over samples: arrays (samples, robots) with NaN for what is missing.

numpy's nan-functions warn on a column without any value; a robot never seen is normal here,
so these give NaN for it quietly.
"""

from __future__ import annotations

import numpy as np


def column_mean(values: np.ndarray) -> np.ndarray:
    """Mean over axis 0 of the non-NaN values; NaN for a column without any."""
    valid = ~np.isnan(values)
    n = valid.sum(axis=0)
    total = np.where(valid, values, 0.0).sum(axis=0)
    return np.where(n > 0, total / np.maximum(n, 1), np.nan)


def column_median(values: np.ndarray) -> np.ndarray:
    """Median over axis 0 of the non-NaN values; NaN for a column without any."""
    if values.shape[0] == 0:
        return np.full(values.shape[1:], np.nan)
    ordered = np.sort(values, axis=0)  # NaN last
    n = (~np.isnan(values)).sum(axis=0)
    low = np.take_along_axis(ordered, np.maximum((n - 1) // 2, 0)[None], axis=0)[0]
    high = np.take_along_axis(ordered, np.maximum(n // 2, 0)[None], axis=0)[0]
    return np.where(n > 0, (low + high) / 2, np.nan)


def column_min(values: np.ndarray) -> np.ndarray:
    """Minimum over axis 0 ignoring NaN; NaN for a column without any value."""
    low = np.where(np.isnan(values), np.inf, values).min(axis=0)
    return np.where(np.isfinite(low), low, np.nan)


def column_max(values: np.ndarray) -> np.ndarray:
    """Maximum over axis 0 ignoring NaN; NaN for a column without any value."""
    high = np.where(np.isnan(values), -np.inf, values).max(axis=0)
    return np.where(np.isfinite(high), high, np.nan)

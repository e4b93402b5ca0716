"""A robot's distance tables fitted from what it read at distances the camera measured.

Each of the 14 entries of kilolib's tables is the reading at one distance (33, 38, ... 98 mm
centre to centre). An entry is the value at its distance of a straight line fitted to the
readings within ``window_mm`` of it (twice that where too few), so the noise of single
readings averages out and a curve is followed locally. An entry without enough readings
near it is not guessed: the fit is refused, naming the distances that lack data. The tables
are then checked as kilolib needs them (falling wherever it interpolates in them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calibration.errors import MeasurementError
from ohc_protocol.ir_distance import (
    HIGH_ONLY_BELOW,
    IrTableError,
    check_table,
    estimate_distance,
    table_distances_mm,
)

WINDOW_MM = 3.0
MIN_READINGS = 8


@dataclass(frozen=True)
class IrTables:
    """A robot's two tables (14 readings each), and how many readings made each entry."""

    low: tuple[int, ...]
    high: tuple[int, ...]
    support: tuple[int, ...]  # readings used per entry (the smaller of the two tables')

    def estimate(self, low_gain: np.ndarray, high_gain: np.ndarray) -> np.ndarray:
        """kilolib's distance estimates (mm) with these tables."""
        return estimate_distance(
            low_gain, high_gain, np.array(self.low, float), np.array(self.high, float)
        )


def fit_entries(
    distance_mm: np.ndarray,
    reading: np.ndarray,
    window_mm: float = WINDOW_MM,
    min_readings: int = MIN_READINGS,
) -> tuple[np.ndarray, np.ndarray]:
    """Each entry's reading (14,) from local lines through (distance, reading) pairs (m,),
    and the readings used (14,); NaN where too few lie near an entry."""
    entries = table_distances_mm()
    offset = np.asarray(distance_mm, float)[None, :] - entries[:, None]  # (14, m)
    values = np.asarray(reading, float)[None, :]
    result = np.full(entries.size, np.nan)
    support = np.zeros(entries.size, np.int64)
    for width in (window_mm, 2 * window_mm):
        near = np.abs(offset) <= width
        count = near.sum(axis=1)
        todo = np.isnan(result) & (count >= min_readings)
        if not todo.any():
            continue
        w = near[todo].astype(float)
        x, y = offset[todo], np.broadcast_to(values, offset.shape)[todo]
        n = w.sum(axis=1)
        mx, my = (w * x).sum(axis=1) / n, (w * y).sum(axis=1) / n
        sxx = (w * (x - mx[:, None]) ** 2).sum(axis=1)
        sxy = (w * (x - mx[:, None]) * (y - my[:, None])).sum(axis=1)
        slope = np.where(sxx > 1e-9, sxy / np.where(sxx > 1e-9, sxx, 1.0), 0.0)
        result[todo] = my - slope * mx  # the line's value at the entry's distance
        support[todo] = count[todo]
    return result, support


def fit_tables(
    distance_mm: np.ndarray,
    low_gain: np.ndarray,
    high_gain: np.ndarray,
    *,
    who: str = "the listener",
    window_mm: float = WINDOW_MM,
    min_readings: int = MIN_READINGS,
) -> IrTables:
    """Both tables from readings (m,) at camera distances (m,); a gap in the data or tables
    kilolib cannot use are one MeasurementError saying what and where."""
    low, low_n = fit_entries(distance_mm, low_gain, window_mm, min_readings)
    high, high_n = fit_entries(distance_mm, high_gain, window_mm, min_readings)
    missing = np.isnan(low) | np.isnan(high)
    if missing.any():
        where = ", ".join(f"{d:.0f}" for d in table_distances_mm()[missing])
        raise MeasurementError(
            f"{who}: too few readings near {where} mm (at least {min_readings} within "
            f"{2 * window_mm:g} mm each): survey longer, or place robots so they come that close"
        )
    try:
        low_table = check_table(f"{who}'s low-gain", np.clip(low, 0, 1023))
        high_table = check_table(
            f"{who}'s high-gain", np.clip(high, 0, 1023), used_below=HIGH_ONLY_BELOW
        )
    except IrTableError as error:
        raise MeasurementError(f"{error}; the readings are too flat or noisy to fit") from None
    return IrTables(low_table, high_table, tuple(int(v) for v in np.minimum(low_n, high_n)))

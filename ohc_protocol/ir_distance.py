"""kilolib's estimate_distance over arrays: raw IR readings and a robot's two tables -> mm.

A table is 14 readings (``EEPROM_IR_TABLE_ENTRIES``) that fall with distance: entry i is the
reading at 5 * i mm edge to edge, 33 mm (a body) plus that centre to centre. A high-gain
reading below 900 is placed in the high-gain table by linear interpolation (past the last
entry the last segment is extended); above 700 the low-gain reading is placed in the low-gain
table (90 mm past its end); between 700 and 900 the two are blended linearly; a reading
stronger than a table's first entry is 0 mm. The robot returns 33 plus that, as a uint8.
A flat table segment would divide by zero on the robot; ``check_table`` refuses one.
"""

from __future__ import annotations

import numpy as np

from ohc_protocol.errors import OHCError
from ohc_protocol.kilolib import EEPROM_IR_TABLE_ENTRIES

BODY_MM = 33
ENTRY_MM = 5
HIGH_ONLY_BELOW = 900  # high-gain readings below this use the high-gain table
LOW_ABOVE = 700  # high-gain readings above this use the low-gain table (blended between)
LOW_PAST_END_MM = 90  # the low-gain table's answer past its last entry
READING_MAX = 1023


class IrTableError(OHCError):
    """A distance table kilolib cannot use (wrong length, rising or flat where it is used)."""


def table_mm(reading: np.ndarray, table: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Edge-to-edge distance (mm, float) of ``reading`` (..., k) in ``table`` (..., 14),
    interpolated; and whether the reading lies past the table's last entry."""
    reading = np.asarray(reading, float)
    table = np.asarray(table, float)
    # Segment s joins entries s and s + 1; a reading falls in the first segment whose lower
    # end it exceeds (the readings fall with distance).
    above = reading[..., None] > table[..., None, 1:]  # (..., k, 13)
    past_end = ~above.any(axis=-1)
    segment = np.where(past_end, EEPROM_IR_TABLE_ENTRIES - 2, np.argmax(above, axis=-1))
    upper = np.take_along_axis(table, segment, axis=-1)
    lower = np.take_along_axis(table, segment + 1, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        share = (upper - reading) / (upper - lower)
    mm = ENTRY_MM * (segment + share)
    mm = np.where(reading >= table[..., :1], 0.0, mm)  # stronger than the first entry
    return mm, past_end & (reading < table[..., :1])


def estimate_distance(
    low_gain: np.ndarray, high_gain: np.ndarray, low_table: np.ndarray, high_table: np.ndarray
) -> np.ndarray:
    """kilolib's estimate (uint8 mm, centre to centre) of readings (..., k) with each robot's
    tables (..., 14); single readings give a single estimate."""
    high_gain = np.asarray(high_gain, float)
    low_gain = np.asarray(low_gain, float)
    if high_gain.ndim == 0 and low_gain.ndim == 0:
        return estimate_distance(low_gain[None], high_gain[None], low_table, high_table)[0]
    d_high, _ = table_mm(high_gain, high_table)
    d_low, low_past = table_mm(low_gain, low_table)
    d_low = np.where(low_past, LOW_PAST_END_MM, d_low)
    use_high = high_gain < HIGH_ONLY_BELOW
    use_low = high_gain > LOW_ABOVE
    blend = (d_high * (HIGH_ONLY_BELOW - high_gain) + d_low * (high_gain - LOW_ABOVE)) / (
        HIGH_ONLY_BELOW - LOW_ABOVE
    )
    mm = np.where(use_high & use_low, blend, np.where(use_low, d_low, d_high))
    return np.clip(np.floor(BODY_MM + mm), 0, 255).astype(np.uint8)


def table_distances_mm() -> np.ndarray:
    """The centre-to-centre distance (mm) each table entry stands for: 33, 38, ..., 98."""
    return BODY_MM + ENTRY_MM * np.arange(EEPROM_IR_TABLE_ENTRIES, dtype=float)


def check_table(name: str, table, *, used_below: float = READING_MAX + 1) -> tuple[int, ...]:
    """``table`` as 14 whole readings, refused unless it falls strictly wherever kilolib
    interpolates in it (readings below ``used_below``; saturated entries before may be flat)."""
    values = tuple(int(round(v)) for v in table)
    if len(values) != EEPROM_IR_TABLE_ENTRIES:
        raise IrTableError(f"{name} table: {len(values)} entries, kilolib's has 14")
    if any(not 0 <= v <= READING_MAX for v in values):
        raise IrTableError(f"{name} table: readings are 0..{READING_MAX}, got {values}")
    distances = table_distances_mm()
    for i in range(1, EEPROM_IR_TABLE_ENTRIES):
        if values[i] >= used_below:
            continue
        if values[i] >= values[i - 1]:
            kind = "flat" if values[i] == values[i - 1] else "rising"
            raise IrTableError(
                f"{name} table is {kind} between {distances[i - 1]:.0f} and {distances[i]:.0f} "
                f"mm ({values[i - 1]} then {values[i]}): kilolib needs readings that fall "
                "with distance (a flat segment divides by zero on the robot)"
            )
    return values

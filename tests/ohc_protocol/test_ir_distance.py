"""kilolib's estimate_distance over arrays, and the tables it can use."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ohc_protocol.ir_distance import (
    IrTableError,
    check_table,
    estimate_distance,
    table_distances_mm,
)

STEPS = np.arange(14)
HIGH = np.round(1000 * 0.84**STEPS)
LOW = np.round(700 * 0.80**STEPS + 20)


def test_a_reading_at_an_entry_is_that_entrys_distance():
    # High-gain readings below 700 use the high-gain table alone: entries 2.. of HIGH.
    for i in range(3, 14):
        assert estimate_distance(0, HIGH[i], LOW, HIGH) == 33 + 5 * i
    assert estimate_distance(0, (HIGH[5] + HIGH[6]) / 2, LOW, HIGH) == 33 + 27  # halfway: 27.5


def test_strong_readings_use_the_low_gain_table_and_past_its_end_90_mm():
    saturated = 1023
    assert estimate_distance(LOW[0] + 5, saturated, LOW, HIGH) == 33  # stronger than entry 0
    assert estimate_distance(LOW[1], saturated, LOW, HIGH) == 38
    assert estimate_distance(LOW[13] - 5, saturated, LOW, HIGH) == 33 + 90


def test_between_700_and_900_the_two_tables_are_blended():
    high = 800.0  # halfway between 700 and 900
    d_high = 5 * (1 + (HIGH[1] - high) / (HIGH[1] - HIGH[2]))
    low = LOW[2]
    expected = 33 + (d_high + 10.0) / 2
    assert estimate_distance(low, high, LOW, HIGH) == int(np.floor(expected))


@given(st.floats(0, 1023), st.floats(0, 1023))
def test_estimates_are_whole_millimetres_from_33_on(low, high):
    value = estimate_distance(low, high, LOW, HIGH)
    assert value.dtype == np.uint8 and 33 <= int(value) <= 255


def test_arrays_of_robots_each_with_its_own_tables():
    tables_high = np.stack([HIGH, np.round(HIGH * 1.1)])
    tables_low = np.stack([LOW, LOW])
    readings = np.array([[HIGH[6]], [HIGH[6]]])
    got = estimate_distance(np.zeros_like(readings), readings, tables_low, tables_high)
    assert got.shape == (2, 1) and got[0, 0] == 63 and got[1, 0] > 63  # a stronger robot


def test_flat_or_rising_tables_are_refused_naming_where():
    assert check_table("high", HIGH) == tuple(int(v) for v in HIGH)
    flat = HIGH.copy()
    flat[7] = flat[6]
    with pytest.raises(IrTableError, match="flat between 63 and 68 mm"):
        check_table("high", flat)
    rising = LOW.copy()
    rising[3] = rising[2] + 1
    with pytest.raises(IrTableError, match="rising between 43 and 48 mm"):
        check_table("low", rising)
    saturated = HIGH.copy()
    saturated[:2] = 1023  # flat where kilolib never interpolates (readings >= 900)
    assert check_table("high", saturated, used_below=900)[0] == 1023
    with pytest.raises(IrTableError, match="14"):
        check_table("low", LOW[:10])
    assert table_distances_mm()[[0, -1]].tolist() == [33.0, 98.0]

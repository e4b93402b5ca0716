"""Motor values for tests, chosen from the lab's hidden truths (tests may read them)."""

from __future__ import annotations

import numpy as np

from sim_backend.world.motion import OFF_L, OFF_R, SLOPE_L, SLOPE_R

LEFT = (OFF_L, SLOPE_L)
RIGHT = (OFF_R, SLOPE_R)


def common_value(truths, sides=(LEFT, RIGHT)) -> int:
    """A motor value inside every robot's active band (effect 0.5..2) on the given sides."""
    table = truths.motor_table
    low = max((table[:, off] + 0.5 * table[:, slope]).max() for off, slope in sides)
    high = min((table[:, off] + 2.0 * table[:, slope]).min() for off, slope in sides)
    assert np.ceil(low) <= np.floor(high), "no motor value moves every robot"
    return int(np.ceil((low + high) / 2))

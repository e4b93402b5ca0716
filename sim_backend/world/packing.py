"""The layout of a world's parameters packed for the compiled kernels: floats (wp), ints (ip),
and each robot's senses (its message model and light noise).

Rule codes (``STATION``, ``KILOMBO``) select ours or Kilombo's rule in a kernel, and
``tick_of`` gives the kilo_ticks of a step, the same way in Python and in the kernels.
"""

from __future__ import annotations

import math

import numba

(
    W_HALF_W,
    W_HALF_H,
    W_DIAMETER,
    W_PUSH,
    W_RADIUS,
    W_P_SUCCESS,
    W_DIST_NOISE,
    W_DIST_COEFF,
    W_LIGHT_NOISE,
    W_SENSOR_OFFSET,
    W_CELL,
    W_PIVOT,
    W_COS_LEG,
    W_SIN_LEG,
    W_TICKS_PER_STEP,
    W_REACH,
) = range(16)
N_WP = 16
(
    I_PERIOD,
    I_PASSES,
    I_USE_GRID,
    I_COLS,
    I_ROWS,
    I_FIELD,
    I_TIMED,
    I_MOTORS,
    I_CONTACTS,
    I_WALLS,
    I_DISTANCE,
    I_DELIVERY,
    I_MEASURED,
    I_PAIR_PUSHES,
    I_OBSTACLES,
) = range(15)
N_IP = 15
# wp ends with the obstacles, 4 floats each (x_min, y_min, x_max, y_max; ip[I_OBSTACLES] of them)
# Each robot's own senses, per run (runs, robots, N_SENSE): its light sensor's noise (sd,
# light units), the share of messages sent to it that it hears (times the distance model),
# its distance estimate's bias and noise (mm), and how many points its own reception curve
# has (0: none, the world's model; else ``curves`` (robots, CURVE_ROWS, CURVE_POINTS): true
# distance, reception, estimate bias and spread at each point).
S_LIGHT_NOISE, S_P_SUCCESS, S_DIST_BIAS, S_DIST_NOISE, S_CURVE = range(5)
N_SENSE = 5
C_MM, C_P, C_BIAS, C_SPREAD = range(4)
CURVE_ROWS = 4
CURVE_POINTS = 24
STATION, KILOMBO = 0, 1
RULE_CODES = {"station": STATION, "kilombo": KILOMBO}
TICK_EPSILON = 1e-9  # so that k x 0.62 = 31.000... is tick 31, not 30


@numba.njit(cache=True, inline="always", error_model="numpy")
def tick_of(step, ticks_per_step, timed):
    """kilo_ticks during ``step``: the step itself, or floor(step x dt x 31) when timed."""
    if not timed:
        return step
    return int(math.floor(step * ticks_per_step + TICK_EPSILON))


def steps_to_reach(step: int, tick: int, ticks_per_step: float, timed: bool) -> int:
    """The number of steps from ``step`` on that run before kilo_ticks reaches ``tick``."""
    if not timed:
        return max(0, tick - step)
    end = max(step, int(math.ceil(tick / ticks_per_step)) - 1)
    while end > step and tick_of(end - 1, ticks_per_step, True) >= tick:
        end -= 1
    while tick_of(end, ticks_per_step, True) < tick:
        end += 1
    return end - step

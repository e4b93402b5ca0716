"""glibc's ``rand()`` after ``srand(seed)``, so that Kilombo's random placements can be drawn
as Kilombo draws them.

glibc's default generator (TYPE_3) is an additive lagged-Fibonacci generator with lags 3 and
31 on 32-bit words: the 34 first words come from the seed by the Park-Miller step
(16807 x r mod 2^31 - 1, seed 0 read as 1), 310 more are discarded, and each output is the
newest word shifted right by one bit (0 .. RAND_MAX = 2^31 - 1).
"""

from __future__ import annotations

import numba
import numpy as np

RAND_MAX = 2**31 - 1
_LAG_LONG, _LAG_SHORT = 31, 3
_DISCARDED = 310


@numba.njit(cache=True, error_model="numpy")
def _draws(seed, count):
    """The first ``count`` outputs of rand() after srand(seed) (seed as a 32-bit unsigned)."""
    total = 34 + _DISCARDED + count
    r = np.empty(total, np.int64)
    r[0] = 1 if seed == 0 else seed
    if r[0] >= 2**31:  # srand takes an unsigned int, the state holds it as a signed int
        r[0] -= 2**32
    for i in range(1, 31):
        word = (16807 * r[i - 1]) % RAND_MAX  # Python-style modulo: Schrage's sign fix-up
        r[i] = word
    for i in range(31, 34):
        r[i] = r[i - _LAG_LONG]
    for i in range(34, total):
        r[i] = (r[i - _LAG_LONG] + r[i - _LAG_SHORT]) & 0xFFFFFFFF
    return (r[34 + _DISCARDED :] & 0xFFFFFFFF) >> 1


def rand_draws(seed: int, count: int) -> np.ndarray:
    """The first ``count`` values of glibc's rand() after srand(seed), as int64."""
    if count < 0:
        raise ValueError(f"count must be non-negative, got {count}")
    return _draws(int(seed) & 0xFFFFFFFF, int(count))

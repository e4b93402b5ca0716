"""RW-PVM's random choices: kilolib's rand_hard() stream and the roulette wheel, in integers.

The C program (firmware/lib/pvm_family.c) draws with the native runtime's rand_hard()
(splitmix64 per robot, its high byte), seeded from the run's generator as ``robot_seeds``
does; the vectorised controller keeps the same 64-bit state in two int32 state fields, so
both draw the same bytes and pick the same factor at every decision.

The wheel: a 16-bit draw u (two bytes, high first) picks factor k of the available ones
when (u * total) >> 16 falls in k's share of the total of their weights. A factor that is
not available gets no share (its weight goes to the others in proportion to theirs); if
every available factor weighs 0 they share the wheel equally.
"""

from __future__ import annotations

import numba
import numpy as np

FACTORS = ("momentum", "cognitive", "social")
MOMENTUM, COGNITIVE, SOCIAL = range(3)
WEIGHT_UNITS = 10_000  # weights are held as integer shares of this total
GOLDEN = np.uint64(0x9E3779B97F4A7C15)
MIX1 = np.uint64(0xBF58476D1CE4E5B9)
MIX2 = np.uint64(0x94D049BB133111EB)


def integer_weights(weights: tuple[float, float, float]) -> tuple[int, int, int]:
    """The weights as integer shares of WEIGHT_UNITS (their sum must be positive)."""
    total = sum(weights)
    return tuple(int(round(w / total * WEIGHT_UNITS)) for w in weights)  # type: ignore[return-value]


def split_seeds(seeds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """uint64 seeds as their (low, high) 32-bit halves, each stored as int32."""
    seeds = seeds.astype(np.uint64)
    low = (seeds & np.uint64(0xFFFFFFFF)).astype(np.uint32).view(np.int32)
    high = (seeds >> np.uint64(32)).astype(np.uint32).view(np.int32)
    return low, high


@numba.njit(cache=True, inline="always", error_model="numpy")
def rand_hard(state, r, i, f_low, f_high):
    """The next rand_hard() byte of robot i of run r (its state in fields f_low, f_high)."""
    low = np.uint64(np.uint32(state[r, i, f_low]))
    high = np.uint64(np.uint32(state[r, i, f_high]))
    z = (low | (high << np.uint64(32))) + GOLDEN
    state[r, i, f_low] = np.int32(np.uint32(z & np.uint64(0xFFFFFFFF)))
    state[r, i, f_high] = np.int32(np.uint32(z >> np.uint64(32)))
    z = (z ^ (z >> np.uint64(30))) * MIX1
    z = (z ^ (z >> np.uint64(27))) * MIX2
    return np.int64((z ^ (z >> np.uint64(31))) >> np.uint64(56))


@numba.njit(cache=True, inline="always", error_model="numpy")
def spin(u, w_momentum, w_cognitive, w_social, social_available):
    """The factor a 16-bit draw ``u`` picks (cognition is always available)."""
    wm, wc = w_momentum, w_cognitive
    ws = w_social if social_available else 0
    total = wm + wc + ws
    if total == 0:  # every available factor weighs 0: equal shares
        wm, wc = 1, 1
        ws = 1 if social_available else 0
        total = wm + wc + ws
    pick = (u * total) >> 16
    if pick < wm:
        return MOMENTUM
    if pick < wm + wc:
        return COGNITIVE
    return SOCIAL

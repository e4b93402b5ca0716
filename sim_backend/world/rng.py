"""Per-run random streams usable inside compiled kernels (splitmix64), seeded from one seed.

Every Monte-Carlo run owns its own stream, derived from (seed, global run index), so a
study's results do not depend on how its runs are split into chunks or processes.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_GAMMA = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_INV53 = 1.0 / 9007199254740992.0


def run_seed_sequence(seed: int, run: int, purpose: int) -> np.random.SeedSequence:
    """The seed sequence of one global run index for one purpose (0 set-up, 1 kernel stream)."""
    return np.random.SeedSequence(entropy=int(seed), spawn_key=(int(run), int(purpose)))


def setup_generator(seed: int, run: int) -> np.random.Generator:
    """The numpy Generator that draws a run's initial poses, robot profiles and phases."""
    return np.random.Generator(np.random.PCG64(run_seed_sequence(seed, run, 0)))


def kernel_states(seed: int, first_run: int, runs: int) -> np.ndarray:
    """The splitmix64 states (uint64, shape (runs,)) of runs first_run .. first_run+runs-1."""
    return np.array(
        [
            run_seed_sequence(seed, first_run + i, 1).generate_state(1, np.uint64)[0]
            for i in range(runs)
        ],
        dtype=np.uint64,
    )


@numba.njit(cache=True, inline="always", error_model="numpy")
def next_u64(states, r):
    """Advance run r's stream and return the next 64-bit output."""
    z = states[r] + _GAMMA
    states[r] = z
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@numba.njit(cache=True, inline="always", error_model="numpy")
def uniform(states, r):
    """A uniform float in [0, 1) from run r's stream."""
    return float(next_u64(states, r) >> _S11) * _INV53


@numba.njit(cache=True, inline="always", error_model="numpy")
def normal(states, r):
    """A standard normal variate from run r's stream (Box-Muller, one of the pair)."""
    u1 = 1.0 - uniform(states, r)
    u2 = uniform(states, r)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)

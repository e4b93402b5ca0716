"""NPSO's sharing sweep: neighbours within a radius copy the better of their two bests.

The sweep is sequential in the particles (each centre in turn, updates at once, so a best can
travel beyond the radius within one sweep) but independent across runs; it is compiled with
numba and draws its noise from the same numpy Generator as the rest of the study.
"""

from __future__ import annotations

import numba
import numpy as np

from sim_backend.pso.noise import noisy_reading


@numba.njit(cache=True, inline="always", error_model="numpy")
def _same_best(best: np.ndarray, best_true: np.ndarray, i: int, j: int) -> bool:
    """Whether two particles hold the same best already (comparing them could change nothing)."""
    if best_true[i] != best_true[j]:
        return False
    for k in range(best.shape[1]):  # noqa: SIM110 (numba compiles loops, not generators)
        if best[i, k] != best[j, k]:
            return False
    return True


@numba.njit(cache=True, error_model="numpy")
def neighbour_lists(positions: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Each particle's neighbours within ``radius`` (self excluded), in ascending index order.

    Returns (counts (particles,), indices (particles, particles)): row i holds counts[i] indices.
    """
    count, dims = positions.shape
    radius_sq = radius * radius
    counts = np.zeros(count, dtype=np.int64)
    indices = np.empty((count, count), dtype=np.int64)
    for i in range(count):
        for j in range(i + 1, count):
            dist_sq = 0.0
            for k in range(dims):
                delta = positions[i, k] - positions[j, k]
                dist_sq += delta * delta
            if dist_sq <= radius_sq:
                indices[i, counts[i]] = j
                counts[i] += 1
                indices[j, counts[j]] = i
                counts[j] += 1
    return counts, indices


@numba.njit(cache=True, error_model="numpy")
def sweep_run(
    positions: np.ndarray,
    best: np.ndarray,
    best_true: np.ndarray,
    best_read: np.ndarray,
    radius: float,
    sigma: float,
    reevaluate: bool,
    ascending: bool,
    rng: np.random.Generator,
) -> None:
    """One sweep of one run, in place: positions, best (particles, d); best_true, best_read (particles,).

    Each particle in turn (ascending or descending index) is the centre i; every other j
    within ``radius`` of x_i, visited in the same index order, compares n_i with n_j (fresh
    noisy readings of both when ``reevaluate``, else the stored readings) and the better is
    copied to the other. Two particles that already hold the same best are not compared: the
    outcome could not change anything, so no readings are spent on it.
    """
    count = positions.shape[0]
    neighbours, indices = neighbour_lists(positions, radius)
    for a in range(count):
        i = a if ascending else count - 1 - a
        for b in range(neighbours[i]):
            j = indices[i, b] if ascending else indices[i, neighbours[i] - 1 - b]
            if _same_best(best, best_true, i, j):
                continue
            if reevaluate:
                z_i = rng.standard_normal() if sigma > 0.0 else 0.0
                z_j = rng.standard_normal() if sigma > 0.0 else 0.0
                read_i = noisy_reading(best_true[i], sigma, z_i)
                read_j = noisy_reading(best_true[j], sigma, z_j)
            else:
                read_i, read_j = best_read[i], best_read[j]
            if read_i < read_j:
                source, target = i, j
            elif read_j < read_i:
                source, target = j, i
            else:
                continue
            best[target] = best[source]
            best_true[target] = best_true[source]
            best_read[target] = best_read[source]


@numba.njit(cache=True, error_model="numpy")
def sharing_sweep(positions, best, best_true, best_read, radius, sigma, reevaluate, ascending, rng):
    """``sweep_run`` over every run of (runs, particles, ...) arrays, in place."""
    for run in range(positions.shape[0]):
        sweep_run(
            positions[run],
            best[run],
            best_true[run],
            best_read[run],
            radius,
            sigma,
            reevaluate,
            ascending,
            rng,
        )

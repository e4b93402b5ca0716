"""NPSO's sharing sweep: order, spread through a chain, and what it never does."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_backend.pso.neighbourhood import sweep_ascending
from sim_backend.pso.sharing import sharing_sweep


def chain(count=6, spacing=0.8, best_at=0):
    """Particles on a line, each within radius 1 of its two neighbours only."""
    positions = np.zeros((1, count, 2))
    positions[0, :, 0] = np.arange(count) * spacing
    best = positions.copy()
    best_true = np.full((1, count), 10.0) + np.arange(count)
    best_true[0, best_at] = 0.0
    return positions, best, best_true, best_true.copy()


def sweep(positions, best, best_true, best_read, ascending, sigma=0.0, reevaluate=True, seed=0):
    sharing_sweep(
        positions,
        best,
        best_true,
        best_read,
        1.0,
        sigma,
        reevaluate,
        ascending,
        np.random.default_rng(seed),
    )


def test_order_alternates_ascending_on_odd_iterations():
    assert [sweep_ascending(i) for i in range(1, 6)] == [True, False, True, False, True]


def test_ascending_sweep_carries_the_first_best_down_the_whole_chain():
    positions, best, best_true, best_read = chain(best_at=0)
    sweep(positions, best, best_true, best_read, ascending=True)
    assert np.all(best_true == 0.0)
    assert np.allclose(best[0], positions[0, 0])  # beyond the radius of particle 0


def test_descending_sweep_moves_the_first_best_one_step_only():
    positions, best, best_true, best_read = chain(best_at=0)
    sweep(positions, best, best_true, best_read, ascending=False)
    assert best_true[0].tolist() == [0.0, 0.0, 11.0, 12.0, 13.0, 14.0]


def test_descending_sweep_carries_the_last_best_up_the_chain():
    positions, best, best_true, best_read = chain(best_at=5)
    sweep(positions, best, best_true, best_read, ascending=False)
    assert np.all(best_true == 0.0)


def test_particles_out_of_range_keep_their_bests():
    positions, best, best_true, best_read = chain(spacing=1.5, best_at=0)
    before = best_true.copy()
    sweep(positions, best, best_true, best_read, ascending=True)
    assert np.array_equal(best_true, before)


def test_runs_are_independent():
    one = chain(best_at=0)
    two = chain(best_at=5)
    stacked = [np.concatenate([a, b]) for a, b in zip(one, two, strict=True)]
    sweep(*stacked, ascending=True)
    sweep(*one, ascending=True)
    sweep(*two, ascending=True)
    assert np.array_equal(stacked[2][0], one[2][0])
    assert np.array_equal(stacked[2][1], two[2][0])


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 12), st.integers(0, 2**31), st.booleans())
def test_noise_free_sweep_never_worsens_a_best_and_only_copies(count, seed, ascending):
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-2, 2, (3, count, 2))
    best = rng.uniform(-2, 2, (3, count, 2))
    best_true = rng.uniform(0, 10, (3, count))
    before_true, before_best = best_true.copy(), best.copy()
    sweep(positions, best, best_true, best_true.copy(), ascending)
    assert np.all(best_true <= before_true)
    for run in range(3):
        for i in range(count):
            source = np.nonzero(before_true[run] == best_true[run, i])[0]
            assert any(np.array_equal(best[run, i], before_best[run, s]) for s in source)


def test_cached_readings_travel_with_their_best():
    positions, best, best_true, _ = chain(best_at=0)
    best_read = best_true + 0.5
    sweep(positions, best, best_true, best_read, ascending=True, sigma=1.0, reevaluate=False)
    assert np.all(best_read == 0.5) and np.all(best_true == 0.0)

"""The 2-D Wasserstein distance on point sets with known answers, and its rank test."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import wasserstein_distance

from station.procedures.matching.wasserstein import pairwise_wasserstein, rank_test, wasserstein


def test_one_point_each_is_their_distance():
    assert wasserstein([[0.0, 0.0]], [[3.0, 4.0]]) == pytest.approx(5.0)


def test_the_same_set_in_another_order_is_zero():
    a = np.array([[0.0, 0.0], [10.0, 0.0], [5.0, 5.0]])
    assert wasserstein(a, a[::-1]) == 0.0


def test_the_best_pairing_is_found():
    # Pairing (0,0)-(0,1) and (1,0)-(1,1) costs 1 each; the crossed pairing costs sqrt(2).
    assert wasserstein([[0, 0], [1, 0]], [[1, 1], [0, 1]]) == pytest.approx(1.0)
    # A shifted square: every point moves by the shift.
    square = np.array([[0, 0], [0, 2], [2, 0], [2, 2]], dtype=float)
    assert wasserstein(square, square + [3.0, 4.0]) == pytest.approx(5.0)


def test_points_on_a_line_agree_with_the_one_dimensional_distance():
    rng = np.random.default_rng(4)
    a, b = rng.normal(0, 1, 12), rng.normal(0.5, 2, 12)
    on_line = wasserstein(np.column_stack([a, np.zeros(12)]), np.column_stack([b, np.zeros(12)]))
    assert on_line == pytest.approx(wasserstein_distance(a, b))


def test_the_pairwise_matrix_holds_each_pair():
    sets = np.random.default_rng(5).normal(0, 10, (5, 6, 2))
    matrix = pairwise_wasserstein(sets)
    assert np.allclose(matrix, matrix.T) and np.all(np.diag(matrix) == 0)
    assert matrix[1, 3] == pytest.approx(wasserstein(sets[1], sets[3]))


def test_a_displaced_real_set_gets_the_smallest_p_value():
    rng = np.random.default_rng(6)
    sims = rng.normal(0, 20, (19, 10, 2))
    test = rank_test(rng.normal(0, 20, (10, 2)) + [200.0, 0.0], sims)
    assert test.p_value == pytest.approx(1 / 20)
    assert test.real_mm > test.baseline_mm.max()


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), points=st.integers(2, 6), spread=st.floats(1.0, 100.0))
def test_exchangeable_sets_give_uniform_p_values(seed, points, spread):
    # When the real set is drawn like the simulated ones, its rank among them is uniform:
    # p is (k + 1) / (N + 1) for a uniform k (ties are impossible here); bounds are 4 sd.
    rng = np.random.default_rng(seed)
    trials, runs = 200, 9
    p = np.array(
        [
            rank_test(
                rng.normal(0, spread, (points, 2)), rng.normal(0, spread, (runs, points, 2))
            ).p_value
            for _ in range(trials)
        ]
    )
    assert set(np.round(p * (runs + 1)).astype(int)) <= set(range(1, runs + 2))
    assert abs(p.mean() - 0.55) < 0.09  # the mean of (k + 1) / 10, k uniform on 0..9
    for level in (0.2, 0.5):
        share = np.mean(p <= level + 1e-9)
        assert abs(share - level) < 0.13, (level, share)

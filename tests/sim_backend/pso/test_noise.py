"""The square-root noise model: f~ = (sqrt(f) + sigma N(0,1))^2."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim_backend.pso.noise import noisy_fitness


def test_zero_noise_is_exact_and_draws_nothing():
    rng = np.random.default_rng(3)
    state = rng.bit_generator.state
    values = np.array([0.0, 1.5, 9.0])
    assert np.array_equal(noisy_fitness(values, 0.0, rng), values)
    assert rng.bit_generator.state == state


def test_square_root_of_reading_is_gaussian_around_square_root_of_fitness():
    rng = np.random.default_rng(1)
    f, sigma = 4.0, 0.5
    readings = noisy_fitness(np.full(200_000, f), sigma, rng)
    # E[(2 + 0.5 Z)^2] = 4 + 0.25; Var = 4 * 4 * 0.25 + 2 * 0.25^2 = 4.125
    assert readings.mean() == pytest.approx(f + sigma**2, rel=0.01)
    assert readings.var() == pytest.approx(4 * f * sigma**2 + 2 * sigma**4, rel=0.02)


def test_optimum_reads_as_scaled_chi_square():
    readings = noisy_fitness(np.zeros(100_000), 1.5, np.random.default_rng(2))
    assert readings.mean() == pytest.approx(1.5**2, rel=0.02)
    assert np.median(readings) == pytest.approx(0.4549 * 1.5**2, rel=0.03)  # chi2_1 median


@given(st.floats(0, 1e6), st.floats(0, 10), st.integers(0, 2**32 - 1))
def test_readings_are_non_negative_and_fresh(f, sigma, seed):
    rng = np.random.default_rng(seed)
    readings = noisy_fitness(np.full(4, f), sigma, rng)
    assert np.all(readings >= 0)
    if sigma > 0.01 and f < 1e4:
        assert len(set(readings.tolist())) > 1


def test_compiled_reading_is_the_same_model_as_the_array_form():
    from sim_backend.pso.noise import noisy_reading

    f = np.array([0.0, 0.3, 4.0, 250.0])
    z = np.random.default_rng(8).standard_normal(4)
    expected = noisy_fitness(f, 0.7, np.random.default_rng(8))
    assert np.allclose([noisy_reading(a, 0.7, b) for a, b in zip(f, z, strict=True)], expected)
    assert noisy_reading(2.5, 0.0, 1.3) == 2.5

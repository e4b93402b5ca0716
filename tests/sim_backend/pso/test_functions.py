"""Known answers for the study's functions and settings."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim_backend.pso.functions import (
    make_problem,
    rastrigin,
    rastrigin_axis_minima,
    rosenbrock,
    sphere,
)
from sim_backend.pso.metrics import rastrigin_region


@pytest.mark.parametrize("dims", [1, 2, 3, 7])
def test_sphere_and_rastrigin_optimum_at_origin(dims):
    origin = np.zeros(dims)
    assert sphere(origin) == 0.0
    assert rastrigin(origin) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("dims", [2, 3, 7])
def test_rosenbrock_optimum_at_ones(dims):
    assert rosenbrock(np.ones(dims)) == 0.0
    assert rosenbrock(np.zeros(dims)) == pytest.approx(dims - 1)


def test_known_values():
    assert sphere(np.array([3.0, 4.0])) == 25.0
    # Standard Rastrigin at an integer point: each axis adds x^2 (cos(2 pi x) = 1).
    assert rastrigin(np.array([1.0, 0.0])) == pytest.approx(1.0)
    assert rastrigin(np.array([0.5, 0.0])) == pytest.approx(20.25)
    assert rosenbrock(np.array([-1.0, 1.0])) == pytest.approx(4.0)


@given(st.lists(st.floats(-5.12, 5.12), min_size=2, max_size=5))
def test_functions_are_non_negative(values):
    x = np.array(values)
    assert sphere(x) >= 0
    assert rastrigin(x) >= -1e-9
    assert rosenbrock(x) >= 0


def test_arena_problem_optima_and_boxes():
    for function, optimum in [
        ("sphere", (0, 0)),
        ("rastrigin", (0, 0)),
        ("rosenbrock", (100, 100)),
    ]:
        problem = make_problem(function, "arena")
        assert np.allclose(problem.optimum, optimum)
        assert problem.evaluate(problem.optimum) == pytest.approx(0.0, abs=1e-12)
        assert np.allclose(problem.upper, [556.9, 444.5])
        assert problem.radius == 70.0
        assert problem.success_radii == (16.5, 33.0)


def test_standard_boxes():
    assert np.allclose(make_problem("sphere", "standard").upper, 5.12)
    assert np.allclose(make_problem("rosenbrock", "standard").lower, -2.048)
    assert make_problem("rastrigin", "standard").radius == 1.0


def test_arena_rastrigin_rings_from_the_formula():
    """Thesis: first ring of local minima about 368 mm away, next about 520 mm, gap about 14.75."""
    problem = make_problem("rastrigin", "arena")
    minima, _ = rastrigin_axis_minima(problem.phase, 6.0)
    axis_minimum = minima[minima > 1].min() * 100.0  # mm
    assert axis_minimum == pytest.approx(368, abs=1.5)
    first_ring = np.array([axis_minimum, 0.0])
    second_ring = np.array([axis_minimum, axis_minimum])
    assert np.linalg.norm(second_ring) == pytest.approx(520, abs=3)
    f_first, f_second = problem.evaluate(first_ring), problem.evaluate(second_ring)
    assert f_first == pytest.approx(14.75, abs=0.1)
    assert f_second - f_first == pytest.approx(14.75, abs=0.1)
    # Each is a local minimum: a small step in any direction climbs.
    for point in (first_ring, second_ring):
        for step in ([1, 0], [-1, 0], [0, 1], [0, -1]):
            assert problem.evaluate(point + np.array(step)) > problem.evaluate(point)


def test_rastrigin_regions():
    problem = make_problem("rastrigin", "arena")
    points = np.array([[0, 0], [150, -100], [368, 0], [0, -368], [368, 368], [-300, 300]])
    assert rastrigin_region(problem, points).tolist() == [0, 0, 1, 1, 2, 2]
    standard = make_problem("rastrigin", "standard")
    assert rastrigin_region(standard, np.array([[0.1, 0], [1, 0], [1, -1], [2, 0]])).tolist() == [
        0,
        1,
        2,
        3,
    ]


def test_bad_dimensions_are_refused():
    with pytest.raises(ValueError, match="2-dimensional"):
        make_problem("sphere", "arena", dims=3)

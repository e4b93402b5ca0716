"""Canonical PSO and NPSO: convergence without noise, inertia schedule, determinism."""

import numpy as np
import pytest

from sim_backend.pso.canonical import run_pso
from sim_backend.pso.functions import make_problem
from sim_backend.pso.neighbourhood import run_npso
from sim_backend.pso.params import SwarmParams

ALGORITHMS = [run_pso, run_npso]


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("setting", ["standard", "arena"])
def test_reaches_the_optimum_on_the_noise_free_sphere(algorithm, setting):
    problem = make_problem("sphere", setting)
    trace = algorithm(problem, SwarmParams(), 20, np.random.default_rng(5))
    distance = np.linalg.norm(trace.final_best - problem.optimum, axis=1)
    assert np.all(distance < problem.success_radii[0] / 100)
    assert np.all(trace.progression[:, -1] < 1e-8)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_progression_never_rises_without_noise(algorithm):
    problem = make_problem("rastrigin", "standard")
    trace = algorithm(problem, SwarmParams(iterations=40), 10, np.random.default_rng(0))
    assert trace.progression.shape == (10, 41)
    assert np.all(np.diff(trace.progression, axis=1) <= 1e-12)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_positions_stay_in_the_box(algorithm):
    problem = make_problem("rosenbrock", "arena")
    trace = algorithm(problem, SwarmParams(iterations=20, sigma=0.5), 8, np.random.default_rng(1))
    assert np.all(trace.final_best >= problem.lower) and np.all(trace.final_best <= problem.upper)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("memory", ["reevaluate", "cache"])
def test_same_seed_same_runs(algorithm, memory):
    problem = make_problem("rastrigin", "arena")
    params = SwarmParams(iterations=15, sigma=1.0, memory=memory)
    one = algorithm(problem, params, 6, np.random.default_rng(9))
    two = algorithm(problem, params, 6, np.random.default_rng(9))
    other = algorithm(problem, params, 6, np.random.default_rng(10))
    assert np.array_equal(one.final_best, two.final_best)
    assert np.array_equal(one.progression, two.progression)
    assert not np.array_equal(one.final_best, other.final_best)


def test_memory_modes_agree_without_noise():
    problem = make_problem("sphere", "standard")
    for algorithm in ALGORITHMS:
        runs = [
            algorithm(problem, SwarmParams(iterations=10, memory=m), 4, np.random.default_rng(2))
            for m in ("reevaluate", "cache")
        ]
        assert np.array_equal(runs[0].final_best, runs[1].final_best)


def test_noise_hurts_accuracy():
    problem = make_problem("sphere", "arena")
    clean = run_pso(problem, SwarmParams(), 20, np.random.default_rng(3))
    noisy = run_pso(problem, SwarmParams(sigma=0.5), 20, np.random.default_rng(3))
    assert noisy.progression[:, -1].mean() > 100 * clean.progression[:, -1].mean()


def test_linear_inertia_schedule():
    params = SwarmParams(iterations=101, schedule="linear")
    assert params.inertia_at(1) == pytest.approx(0.9)
    assert params.inertia_at(51) == pytest.approx(0.65)
    assert params.inertia_at(101) == pytest.approx(0.4)
    assert SwarmParams().inertia_at(37) == 0.5


def test_evaluation_count():
    trace = run_pso(
        make_problem("sphere", "standard"), SwarmParams(iterations=10), 3, np.random.default_rng(0)
    )
    assert trace.evaluations == 3 * 30 * 11


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_threads_change_nothing_but_the_time(algorithm):
    problem = make_problem("rastrigin", "arena")
    params = SwarmParams(iterations=12, sigma=1.0)
    one = algorithm(problem, params, 19, np.random.default_rng(4), threads=1)
    two = algorithm(problem, params, 19, np.random.default_rng(4), threads=2)
    assert np.array_equal(one.final_best, two.final_best)
    assert np.array_equal(one.progression, two.progression)
    assert one.final_best.shape == (19, 2)

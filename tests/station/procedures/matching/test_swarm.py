"""Swarm figures: successes and their times, ranks in the ensemble, convergence, final positions."""

import numpy as np
import pandas as pd
import pytest

from station.procedures.matching import MatchContext, MatchSettings
from station.procedures.matching.align import align
from station.procedures.matching.stats import percentile_of
from station.procedures.matching.swarm import (
    compare_convergence,
    compare_final,
    success_figures,
    success_times,
)
from station.procedures.matching.synthetic import table

STEP = 0.1
T = np.round(np.arange(0, 60.0 + 1e-9, STEP), 10)


def context(**extra):
    return MatchContext(
        field=lambda x, y: (np.square(x) + np.square(y)) / 1000.0,
        minimum_mm=(0.0, 0.0),
        success_radius_mm=30.0,
        assumed_speed_mm_s=7.0,
        assumed_pivot_deg_s=20.0,
        **extra,
    )


def approach(arrive_s, stay=True):
    """x: driving to the minimum from 200 mm at 10 mm/s from t = arrive_s - 20; then staying,
    or driving on through it."""
    x = np.clip(200.0 - 10.0 * (T - (arrive_s - 20.0)), 0.0, 200.0)
    if not stay:
        x = 200.0 - 10.0 * (T - (arrive_s - 20.0))
        x = np.clip(x, -300.0, 200.0)
    return x


def four_robots():
    """Robot 0 arrives at 25 s and stays; 1 drives through; 2 is declared at 20 s far away;
    3 arrives at 25 s and is lost near the minimum for 2 s at 40 s, then stays."""
    x = np.stack(
        [approach(25.0), approach(25.0, stay=False), np.full(T.shape, 300.0), approach(25.0)],
        axis=-1,
    )
    state = np.zeros(x.shape, dtype=np.int8)
    state[T >= 20.0, 2] = 4
    return x, state


def tables(x, state, runs=1):
    poses = {
        "t_s": T,
        "x_mm": np.broadcast_to(x, (runs, *x.shape)).copy(),
        "y_mm": np.zeros((runs, *x.shape)),
        "theta_rad": np.zeros((runs, *x.shape)),
    }
    frame = table(poses)
    frame["state"] = np.broadcast_to(state, (runs, *x.shape)).ravel()
    return frame


def test_success_is_a_stay_near_the_minimum_or_a_declaration():
    x, state = four_robots()
    real = tables(x, state)
    real.loc[(real["uid"] == 3) & real["t_s"].between(5.0, 6.0), ["x_mm", "y_mm"]] = np.nan
    aligned = align(real, tables(x, state, runs=2))
    settings = MatchSettings(still_s=5.0, still_mm=0.5)
    times = success_times(
        aligned.t_s, aligned.real, context(success_state=4), settings, aligned.step_s
    )[0]
    # robot 0: within 30 mm from 22 s, at rest from 25 s: 5 s at rest are complete at 30 s
    assert times[0] == pytest.approx(30.0, abs=STEP)
    assert np.isinf(times[1])
    assert times[2] == pytest.approx(20.0)
    undeclared = success_times(aligned.t_s, aligned.real, context(), settings, aligned.step_s)[0]
    assert np.isinf(undeclared[2])


def test_a_loss_restarts_the_stay():
    x, state = four_robots()
    real = tables(x, state)
    lost = (real["uid"] == 3) & real["t_s"].between(28.0, 29.0)
    real.loc[lost, ["x_mm", "y_mm", "theta_rad"]] = np.nan
    aligned = align(real, tables(x, state, runs=2), max_gap_s=0.5)
    settings = MatchSettings(still_s=5.0, still_mm=0.5)
    times = success_times(aligned.t_s, aligned.real, context(), settings, aligned.step_s)[0]
    assert times[0] == pytest.approx(30.0, abs=STEP)
    assert times[3] == pytest.approx(29.0 + STEP + 5.0, abs=2 * STEP)


def test_counts_first_and_half_success():
    times = np.array([[12.0, np.inf, 3.0, 40.0], [np.inf, np.inf, np.inf, 5.0]])
    figures = success_figures(times)
    assert figures.count.tolist() == [3, 1]
    assert figures.first_s.tolist() == [3.0, 5.0]
    assert figures.half_s.tolist() == [12.0, np.inf]  # the 2nd of 4 robots


def test_percentiles_are_mid_ranks():
    assert percentile_of(5.0, np.array([1.0, 5.0, 9.0, 9.0])) == pytest.approx(37.5)
    assert percentile_of(np.inf, np.array([1.0, np.inf])) == pytest.approx(75.0)
    assert percentile_of(0.0, np.array([1.0, 2.0])) == 0.0
    ranks = percentile_of(np.array([1.0, 10.0]), np.array([[0.0, 20.0], [2.0, 30.0]]))
    assert ranks.tolist() == [50.0, 0.0]


def test_convergence_is_the_true_field_at_the_robots():
    x, state = four_robots()
    real = tables(x, state)
    ensemble = pd.concat([tables(x + 10.0 * k, state).assign(run=k) for k in range(5)])
    aligned = align(real, ensemble)
    conv = compare_convergence(aligned, context().field)
    expected = x**2 / 1000.0
    assert np.allclose(conv.real_best, expected.min(axis=1))
    assert np.allclose(conv.real_mean, expected.mean(axis=1))
    assert conv.sim_best.shape == (5, len(T))
    assert np.allclose(conv.best_band[0], conv.sim_best.mean(axis=0))
    assert np.all(conv.best_band[1] <= conv.best_band[0] + 1e-12)
    assert np.all(conv.best_band[0] <= conv.best_band[2] + 1e-12)
    # the real run is the ensemble's lowest member: inside the band only where they tie
    assert 0.0 <= conv.share_best_in_band < 1.0


def test_final_positions_are_the_last_known_ones():
    x, state = four_robots()
    real = tables(x, state)
    real.loc[(real["uid"] == 0) & (real["t_s"] > 50.0), ["x_mm", "y_mm", "theta_rad"]] = np.nan
    sims = pd.concat([tables(x, state).assign(run=k) for k in range(4)])
    final = compare_final(align(real, sims))
    assert final.uid.tolist() == [0, 1, 2, 3]
    assert np.allclose(final.real_mm[:, 0], x[-1])  # robot 0 stayed put before it was lost
    assert final.test.real_mm == pytest.approx(0.0)
    assert final.test.p_value == 1.0

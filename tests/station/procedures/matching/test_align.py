"""Real runs and ensembles on one clock: exact on linear motion, offsets, losses, bad tables."""

import numpy as np
import pandas as pd
import pytest

from station.procedures.matching import MatchError
from station.procedures.matching.align import align


def rows(run, t, uid, x, y, theta, state=0):
    n = len(t)
    return pd.DataFrame(
        {
            "run": np.full(n, run),
            "t_s": t,
            "tick": np.rint(np.asarray(t) * 31).astype(int),
            "uid": np.full(n, uid),
            "x_mm": x,
            "y_mm": y,
            "theta_rad": theta,
            "state": np.full(n, state),
        }
    )


def moving(run, t, uid, offset_s=0.0):
    """A robot driving at (3, -2) mm/s, turning at 0.05 rad/s through +-pi."""
    s = np.asarray(t) - offset_s
    theta = np.angle(np.exp(1j * (np.pi - 0.1 + 0.05 * s)))
    return rows(run, t, uid, 100 + 3 * s, -2 * s, theta)


def ensemble_table(runs=3, duration=10.0):
    ticks = np.arange(0, int(duration * 31) + 1, 3)
    t = ticks / 31
    return pd.concat([moving(r, t, u) for r in range(runs) for u in (4, 9)], ignore_index=True)


def camera_times(duration=10.0, seed=0):
    """Irregular frame times (about 12 per second), starting shortly after RUN."""
    steps = np.random.default_rng(seed).uniform(0.06, 0.1, int(duration * 20))
    t = 0.02 + np.cumsum(steps)
    return t[t <= duration]


def test_linear_motion_lands_exactly_on_the_grid():
    t = camera_times()
    real = pd.concat([moving(0, t, 4), moving(0, t, 9)], ignore_index=True)
    aligned = align(real, ensemble_table())
    grid = aligned.t_s
    assert grid[0] >= t[0] and grid[-1] <= t[-1]
    assert aligned.real.x_mm.shape == (1, len(grid), 2)
    assert aligned.sim.x_mm.shape == (3, len(grid), 2)
    assert np.allclose(aligned.real.x_mm[0, :, 0], 100 + 3 * grid)
    assert np.allclose(aligned.real.y_mm[0, :, 1], -2 * grid)
    expected = np.angle(np.exp(1j * (np.pi - 0.1 + 0.05 * grid)))
    assert np.allclose(
        np.angle(np.exp(1j * (aligned.real.theta_rad[0, :, 0] - expected))), 0, atol=1e-3
    )
    # the grid is made of the ensemble's own sample times (every 3 ticks), thinned to about
    # the camera's interval: the simulated poses are taken as they are
    ticks = grid * 31
    assert np.allclose(ticks, np.rint(ticks)) and np.all(np.rint(ticks) % 3 == 0)
    assert np.median(np.diff(grid)) == pytest.approx(3 / 31)
    assert np.allclose(aligned.sim.x_mm, 100 + 3 * grid[None, :, None])


def test_the_offset_moves_the_real_run_onto_the_simulated_clock():
    t = camera_times() + 0.5  # the real robots started half a second after RUN
    real = pd.concat([moving(0, t, 4, offset_s=0.5), moving(0, t, 9, offset_s=0.5)])
    aligned = align(real, ensemble_table(), offset_s=0.5)
    assert aligned.offset_s == 0.5
    assert np.allclose(aligned.real.x_mm[0], aligned.sim.x_mm[0])
    unshifted = align(real, ensemble_table())
    assert np.allclose(unshifted.real.x_mm[0] - unshifted.sim.x_mm[0], -1.5)


def test_short_losses_are_bridged_and_long_ones_stay_unknown():
    t = np.arange(0, 20.0001, 0.1)
    real = moving(0, t, 4)
    other = moving(0, t, 9)
    lost_short = (t > 3.0) & (t < 4.0)  # about 1 s: rows with NaN poses
    lost_long = (t > 10.0) & (t < 13.5)  # 3.5 s: rows missing altogether
    real.loc[lost_short, ["x_mm", "y_mm", "theta_rad"]] = np.nan
    real = pd.concat([real[~lost_long], other], ignore_index=True)
    aligned = align(real, ensemble_table(duration=20.0), max_gap_s=2.0)
    grid = aligned.t_s
    x = aligned.real.x_mm[0, :, 0]
    short = (grid > 3.0) & (grid < 4.0)
    long = (grid > 10.0) & (grid < 13.5)
    assert np.allclose(x[short], 100 + 3 * grid[short])
    assert np.isnan(x[long]).all()
    assert (aligned.real.state[0, long, 0] == -1).all()
    assert np.isfinite(x[~long]).all()


def test_a_table_without_a_column_is_refused_by_name():
    real = moving(0, camera_times(), 4).drop(columns="theta_rad")
    with pytest.raises(MatchError, match=r"real run: missing column\(s\) \['theta_rad'\]"):
        align(real, ensemble_table())


def test_different_robots_are_named():
    real = pd.concat([moving(0, camera_times(), 4), moving(0, camera_times(), 7)])
    with pytest.raises(
        MatchError,
        match=r"uid\(s\) \[7\] only in the real run, uid\(s\) \[9\] only in the ensemble",
    ):
        align(real, ensemble_table())


def test_runs_that_share_no_time_are_refused():
    real = pd.concat([moving(0, camera_times() + 30, 4), moving(0, camera_times() + 30, 9)])
    with pytest.raises(MatchError, match="share no time"):
        align(real, ensemble_table())


def test_a_real_table_with_two_runs_is_refused():
    real = pd.concat([moving(0, camera_times(), 4), moving(1, camera_times(), 9)])
    with pytest.raises(MatchError, match=r"expected one run, got runs \[0, 1\]"):
        align(real, ensemble_table())

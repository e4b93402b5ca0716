"""The envelope: the real robot's distance to its ensemble's median against the ensemble's
own spread, the share of time inside the 90% disc, and the robots that leave it most."""

import numpy as np
import pytest

from station.procedures.matching.align import align
from station.procedures.matching.envelope import compare_envelope
from station.procedures.matching.synthetic import table

SAMPLES = 41
T = np.linspace(0.0, 4.0, SAMPLES)


def poses(x, y):
    """A pose dict over (runs, samples, robots) with headings zero."""
    x = np.asarray(x, dtype=float)
    return {"t_s": T, "x_mm": x, "y_mm": np.asarray(y, dtype=float), "theta_rad": np.zeros(x.shape)}


def ring_ensemble(runs=20, radius=30.0, centre=(100.0, 0.0), robots=3):
    """Members spread evenly on a circle around ``centre`` (the same for every robot)."""
    angle = 2 * np.pi * (np.arange(runs) + 0.5) / runs
    x = centre[0] + radius * np.cos(angle)[:, None, None] * np.ones((1, SAMPLES, robots))
    y = centre[1] + radius * np.sin(angle)[:, None, None] * np.ones((1, SAMPLES, robots))
    return poses(x, y)


def test_distance_spread_and_share_inside_on_a_ring():
    # Robot 0 sits at half the ring's radius, then at twice it; robot 1 at the centre;
    # robot 2 outside all the time.
    sim = ring_ensemble()
    real_x = np.full((1, SAMPLES, 3), 100.0)
    real_x[0, :, 0] = np.where(T < 2.0, 115.0, 160.0)
    real_x[0, :, 2] = 200.0
    real = poses(real_x, np.zeros((1, SAMPLES, 3)))
    result = compare_envelope(align(table(real), table(sim)), coverage=0.9, floor_mm=5.0)
    series, robots = result.series, result.robots
    assert np.allclose(series.median_x_mm, 100.0) and np.allclose(
        series.median_y_mm, 0.0, atol=1e-9
    )
    assert np.allclose(series.spread_mm, 30.0) and np.allclose(series.radius_mm, 30.0)
    assert robots.share_inside[0] == pytest.approx(np.mean(T < 2.0))
    assert robots.share_inside[1] == 1.0 and robots.share_inside[2] == 0.0
    assert robots.median_spread_mm == pytest.approx([30.0, 30.0, 30.0])
    assert robots.distance_to_spread[2] == pytest.approx(100.0 / 30.0)
    assert robots.max_distance_mm[0] == pytest.approx(60.0)
    assert result.most_divergent == (2, 0, 1)
    assert result.swarm_share_inside == pytest.approx((np.mean(T < 2.0) + 1.0) / 3)
    # every member sits on the ring, at the radius: inside, all the time
    assert np.all(result.member_shares == 1.0)
    assert robots.share_percentile[2] == 0.0 and robots.share_percentile[1] == 50.0


def test_the_floor_is_the_tracking_precision():
    # Members that all agree have no spread; a real robot 3 mm off is inside a 5 mm floor.
    sim = poses(np.full((4, SAMPLES, 1), 50.0), np.zeros((4, SAMPLES, 1)))
    real = poses(np.full((1, SAMPLES, 1), 53.0), np.zeros((1, SAMPLES, 1)))
    aligned = align(table(real), table(sim))
    assert compare_envelope(aligned, floor_mm=5.0).robots.share_inside[0] == 1.0
    assert compare_envelope(aligned, floor_mm=1.0).robots.share_inside[0] == 0.0


def test_members_of_a_gaussian_ensemble_are_inside_about_ninety_percent_of_the_time():
    rng = np.random.default_rng(3)
    sim = poses(rng.normal(0, 20, (60, SAMPLES, 5)), rng.normal(0, 20, (60, SAMPLES, 5)))
    real = poses(rng.normal(0, 20, (1, SAMPLES, 5)), rng.normal(0, 20, (1, SAMPLES, 5)))
    result = compare_envelope(align(table(real), table(sim)), coverage=0.9, floor_mm=0.0)
    assert np.mean(result.member_shares) == pytest.approx(0.9, abs=0.02)
    assert result.swarm_share_inside == pytest.approx(0.88, abs=0.08)


def test_shares_count_only_the_times_the_real_robot_was_seen():
    sim = ring_ensemble(robots=1)
    real_x = np.full((1, SAMPLES, 1), 100.0)
    real_x[0, T >= 2.0, 0] = np.nan  # lost for the second half
    real = poses(real_x, np.zeros((1, SAMPLES, 1)))
    result = compare_envelope(align(table(real), table(sim)))
    assert result.robots.share_inside[0] == 1.0
    assert result.series.valid[:, 0].sum() == np.sum(T < 2.0)
    assert np.isnan(result.robots_inside[T >= 2.0]).all()

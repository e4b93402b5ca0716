"""Segmentation recovers known straight speeds and pivot rates from camera-like trajectories."""

import numpy as np
import pytest

from station.procedures.matching import MatchSettings
from station.procedures.matching.align import align
from station.procedures.matching.motion import (
    LEFT,
    RIGHT,
    STRAIGHT,
    compare_motion,
    labels,
    rates,
    segments,
)
from station.procedures.matching.synthetic import add_noise, table, walk

ROBOTS = 8
SPEEDS = np.linspace(5.0, 12.0, ROBOTS)  # mm/s
LEFTS = np.linspace(15.0, 50.0, ROBOTS)[::-1]  # deg/s
RIGHTS = LEFTS * np.linspace(0.8, 1.2, ROBOTS)  # each robot's right pivot differs


@pytest.mark.parametrize("rate_hz", [10.0, 30.0])
def test_known_speeds_and_pivot_rates_are_recovered_within_three_percent(rate_hz):
    rng = np.random.default_rng(11)
    poses = walk(rng, 1, ROBOTS, 600.0, rate_hz, SPEEDS, LEFTS, 5.0, right_deg_s=RIGHTS)
    camera = table(add_noise(poses, rng, mm=0.5, deg=1.0))
    aligned = align(camera, camera)
    motion = compare_motion(aligned, SPEEDS, np.column_stack([LEFTS, RIGHTS]), MatchSettings())
    for measured in (motion.straight, motion.left, motion.right):
        assert np.all(measured.segments >= 5), measured.segments
        assert np.all(np.abs(measured.error) < 0.03), measured.error


def test_pivots_move_the_centre_but_are_not_taken_for_driving():
    rng = np.random.default_rng(12)
    poses = walk(rng, 1, ROBOTS, 300.0, 10.0, SPEEDS, LEFTS)
    aligned = align(table(poses), table(poses))
    half = 3
    speed, turn = rates(aligned.t_s, aligned.real, half)
    found = labels(speed, turn, MatchSettings())
    # sample i's rates span the steps i - half .. i + half - 1 (kind[k]: the step k -> k + 1)
    windows = np.lib.stride_tricks.sliding_window_view(poses["kind"], 2 * half, axis=1)
    inner = found[:, half : found.shape[1] - half]
    pure = windows.min(axis=-1) == windows.max(axis=-1)
    pivoting = pure & (windows[..., 0] == 1)
    mostly_pivot = (windows == 1).mean(axis=-1) >= 0.5
    assert np.mean(np.isin(inner[pivoting], [LEFT, RIGHT])) > 0.95
    assert not np.any(inner[mostly_pivot] == STRAIGHT)
    # the turn's direction is told apart: counter-clockwise is left
    turning = turn[:, half : turn.shape[1] - half][pivoting]
    assert np.all((inner[pivoting] == LEFT) <= (turning > 0))
    assert np.all((inner[pivoting] == RIGHT) <= (turning < 0))


def test_a_robot_that_never_moves_has_no_segments():
    rng = np.random.default_rng(13)
    poses = walk(rng, 1, 2, 60.0, 10.0, np.array([7.0, 0.0]), np.array([20.0, 0.0]))
    camera = table(add_noise(poses, rng, mm=0.5, deg=1.0))
    aligned = align(camera, camera)
    found = segments(aligned.t_s, aligned.real, MatchSettings(), aligned.step_s)
    assert not np.any(found.robot == 1)
    motion = compare_motion(aligned, np.array([7.0, 7.0]), np.full((2, 2), 20.0), MatchSettings())
    assert motion.segments[1] == 0 and np.isnan(motion.straight.rate[1])
    assert motion.moved_mm[1] < 5.0 and motion.moved_mm[0] > 50.0  # the camera's noise only


def test_a_robot_without_segments_is_stuck_only_if_it_stayed_where_it_started():
    # Robot 0 never moves; robot 1 drives in short hops (shorter than a measured segment) and
    # stops early; robot 2 walks as its copies do. Each copy of all three walks.
    from station.procedures.matching.verdict import motion_outliers

    rng = np.random.default_rng(4)
    copies = walk(rng, 3, 3, 60.0, 10.0, 7.0, 20.0)
    real = walk(rng, 1, 3, 60.0, 10.0, np.array([0.0, 7.0, 7.0]), np.array([0.0, 20.0, 20.0]))
    samples = len(real["t_s"])
    hops = (np.arange(samples) % 12 < 6) & (np.arange(samples) < samples // 2)  # 0.6 s hops
    step = np.where(hops, 0.7, 0.0)  # mm per sample, straight along x
    real["x_mm"][0, :, 1] = real["x_mm"][0, 0, 1] + np.cumsum(step)
    real["y_mm"][0, :, 1] = real["y_mm"][0, 0, 1]
    real["theta_rad"][0, :, 1] = 0.0
    aligned = align(table(real), table(copies))
    motion = compare_motion(aligned, np.full(3, 7.0), np.full((3, 2), 20.0), MatchSettings())
    assert motion.segments[0] == 0 and motion.segments[1] == 0
    assert motion.moved_mm[1] > 0.25 * motion.sim_moved_mm[1]
    assert motion_outliers(motion).tolist() == [0]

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
from station.procedures.matching.verdict import motion_outliers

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
    # Robot 0 never moves; robot 1 drives in short hops (shorter than a measured segment);
    # robot 2 walks as its copies do. Each copy of all three walks.
    from station.procedures.matching.verdict import motion_outliers

    rng = np.random.default_rng(4)
    copies = walk(rng, 3, 3, 60.0, 10.0, 7.0, 20.0)
    real = walk(rng, 1, 3, 60.0, 10.0, np.array([0.0, 7.0, 7.0]), np.array([0.0, 20.0, 20.0]))
    samples = len(real["t_s"])
    hops = np.arange(samples) % 12 < 6  # 0.6 s hops
    step = np.where(hops, 0.7, 0.0)  # mm per sample, straight along x
    real["x_mm"][0, :, 1] = real["x_mm"][0, 0, 1] + np.cumsum(step)
    real["y_mm"][0, :, 1] = real["y_mm"][0, 0, 1]
    real["theta_rad"][0, :, 1] = 0.0
    aligned = align(table(real), table(copies))
    motion = compare_motion(aligned, np.full(3, 7.0), np.full((3, 2), 20.0), MatchSettings())
    assert motion.segments[0] == 0 and motion.segments[1] == 0
    assert motion.moved_mm[1] > 0.25 * motion.sim_moved_mm[1]
    assert motion_outliers(motion).tolist() == [0]


def drives(plan: list[tuple[float, float]], rate_hz: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """x (samples,) of a robot heading +x that drives each (seconds, mm/s) leg of ``plan``,
    then rests 2 s; and which samples belong to its slow (3 mm/s) legs and their rests."""
    dt, x = 1.0 / rate_hz, 0.0
    xs, slow = [], []
    for seconds, speed in plan:
        leg = x + speed * dt * np.arange(1, int(round(seconds * rate_hz)) + 1)
        x = leg[-1]
        xs += [leg, np.full(int(2 * rate_hz), x)]
        slow += [np.full(len(leg) + int(2 * rate_hz), speed < 5.0)]
    return np.concatenate(xs), np.concatenate(slow)


def test_only_free_motion_is_measured_not_a_robot_held_by_another_or_by_the_wall():
    # Robot 1 drives three free legs at 7 mm/s and four at 3 mm/s with robot 0 beside it
    # (33 mm apart: touching, a robot held back by its neighbour); robot 2 the same, its slow
    # legs along the top wall. Only the free legs count: both drove 7 mm/s.
    from station.procedures.matching.verdict import motion_outliers

    arena = (1113.0, 889.0)
    x, slow = drives([(6.0, 7.0), (6.0, 3.0)] * 3 + [(6.0, 3.0)])
    y1 = np.zeros_like(x)
    y0 = np.where(slow, -33.0, -300.0)  # beside robot 1 on its slow legs, far away otherwise
    y2 = np.where(slow, arena[1] / 2 - 17.0, -200.0)  # at the wall on its slow legs
    xy = np.stack(
        [np.column_stack([x, y0]), np.column_stack([x, y1]), np.column_stack([x - 400, y2])], axis=1
    )
    poses = {
        "t_s": np.arange(len(x)) / 10.0,
        "x_mm": xy[None, ..., 0],
        "y_mm": xy[None, ..., 1],
        "theta_rad": np.zeros((1, *xy.shape[:2])),
    }
    camera = table(add_noise(poses, np.random.default_rng(5), mm=0.3, deg=0.5))
    aligned = align(camera, camera)
    settings, speeds, pivots = MatchSettings(), np.full(3, 7.0), np.full((3, 2), 20.0)
    motion = compare_motion(aligned, speeds, pivots, settings, arena)
    assert motion.straight.segments[1:].tolist() == [3, 3]
    assert np.abs(motion.straight.error[1:]).max() < 0.03, motion.straight.rate
    assert motion_outliers(motion).size == 0
    without_wall = compare_motion(aligned, speeds, pivots, settings)
    assert without_wall.straight.segments[2] >= 7  # the slow legs along the wall count too
    assert motion_outliers(without_wall).tolist() == [2]


def test_a_robot_that_drove_where_the_model_said_it_cannot_is_off_by_an_infinite_share():
    rng = np.random.default_rng(14)
    poses = walk(rng, 1, 2, 120.0, 10.0, np.array([7.0, 7.0]), np.array([20.0, 20.0]))
    camera = table(add_noise(poses, rng, mm=0.5, deg=1.0))
    aligned = align(camera, camera)
    with np.errstate(all="raise"):  # no division warning leaks
        motion = compare_motion(
            aligned, np.array([7.0, 0.0]), np.full((2, 2), 20.0), MatchSettings()
        )
    assert abs(motion.straight.error[0]) < 0.1
    assert motion.straight.error[1] == np.inf
    assert motion_outliers(motion).tolist() == [motion.uid[1]]

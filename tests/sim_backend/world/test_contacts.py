"""Contacts: no overlap is left, walls hold, a moving robot pushes a stopped one."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_backend.world.config import ArenaConfig, FormationConfig, WorldConfig
from sim_backend.world.contacts import max_overlap
from sim_backend.world.world import World
from tests.sim_backend.world.helpers import Scripted


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), robots=st.sampled_from([12, 40, 70]))
def test_no_overlap_left_after_robots_drive_into_each_other(seed, robots):
    config = WorldConfig(robots=robots, arena=ArenaConfig(width_mm=500, height_mm=500), seed=seed)
    world = World(config, runs=2)
    world.attach(Scripted([75, 75]))
    world.run(200)
    for r in range(2):
        assert max_overlap(world.x[r].copy(), world.y[r].copy(), 33.0) < 5e-3  # 5 um


def test_walls_hold():
    config = WorldConfig(robots=20, arena=ArenaConfig(width_mm=300, height_mm=200), seed=3)
    world = World(config, runs=3)
    world.attach(Scripted([75, 75]))
    world.run(31 * 60)  # a minute of driving straight into the walls
    assert np.abs(world.x).max() <= 150 - 16.5 + 1e-9
    assert np.abs(world.y).max() <= 100 - 16.5 + 1e-9


def test_a_moving_robot_pushes_a_stopped_one():
    config = WorldConfig(robots=2, arena=ArenaConfig(width_mm=1000, height_mm=1000))
    poses = np.array([[0.0, 0.0, 0.0], [40.0, 0.0, math.pi / 2]])
    world = World(config, poses=poses)
    world.attach(
        Scripted(np.array([[[75, 75], [0, 0]]]))
    )  # robot 0 drives at robot 1, which stands
    world.run(31 * 10)
    assert world.x[0, 1] > 40.0 + 25.0  # pushed along +x (the overlap is shared half and half)
    assert world.y[0, 1] == 0.0
    assert world.x[0, 1] - world.x[0, 0] >= 33.0 - 1e-6


def test_grid_and_sweep_both_leave_no_overlap_in_a_pile():
    for robots in (40, 200):  # below and above the grid threshold
        config = WorldConfig(robots=robots, formation=FormationConfig(kind="pile"), seed=1)
        world = World(config)
        world.attach(Scripted([75, 75]))
        world.run(100)
        assert max_overlap(world.x[0].copy(), world.y[0].copy(), 33.0) < 5e-3


def test_poses_a_camera_measured_overlapping_are_settled_apart_by_little():
    from sim_backend.world.formation import settle_positions

    arena = ArenaConfig()
    rng = np.random.default_rng(5)
    touching = np.column_stack([np.arange(10) * 33.0 - 150.0, np.zeros(10)])  # a line, touching
    measured = touching + rng.normal(0.0, 1.0, touching.shape)  # the camera's error
    measured[0] = (-arena.width_mm / 2 + 10.0, 0.0)  # and one seen half through the wall
    settled = settle_positions(measured, arena, 33.0)
    assert max_overlap(settled[:, 0].copy(), settled[:, 1].copy(), 33.0) <= 1e-6
    assert np.abs(settled[:, 0]).max() <= arena.width_mm / 2 - 16.5 + 1e-9
    moved = np.hypot(*(settled - measured).T)
    assert np.median(moved[1:]) < 3.0 and moved[0] >= 6.5 - 1e-9
    apart = np.column_stack([np.arange(5) * 100.0, np.zeros(5)])
    assert np.array_equal(settle_positions(apart, arena, 33.0), apart)

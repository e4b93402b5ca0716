"""Motion: straight runs cover the preset's distance, pivots turn at the preset's rate."""

import math

import numpy as np
import pytest

from sim_backend.world.config import ArenaConfig, MotionConfig, WorldConfig
from sim_backend.world.motion import SPEED, TURN_L, TURN_R
from sim_backend.world.world import World
from tests.sim_backend.world.helpers import Scripted

BIG = ArenaConfig(width_mm=4000, height_mm=4000)


def one_robot(preset="thesis", runs=1, robots=1, heading=0.0):
    config = WorldConfig(robots=robots, arena=BIG, motion=MotionConfig(preset=preset))
    poses = np.column_stack(
        [
            np.arange(robots) * 100.0 - 50.0 * (robots - 1),
            np.zeros(robots),
            np.full(robots, heading),
        ]
    )
    return World(config, runs=runs, poses=poses)


def test_forward_covers_7_mm_per_second_in_the_thesis_preset():
    world = one_robot(heading=math.pi / 2)
    world.attach(Scripted([75, 75]))
    world.run(31 * 10)
    assert world.x[0, 0] == pytest.approx(0.0, abs=1e-9)
    assert world.y[0, 0] == pytest.approx(70.0, rel=1e-9)
    assert world.th[0, 0] == pytest.approx(math.pi / 2)


def test_pivot_of_256_ticks_turns_180_degrees_in_the_thesis_preset():
    world = one_robot()
    world.attach(Scripted([75, 0]))  # left motor alone: counter-clockwise
    world.run(256)
    assert abs(world.th[0, 0]) == pytest.approx(math.pi, abs=1e-9)
    world = one_robot()
    world.attach(Scripted([0, 75]))  # right motor alone: clockwise
    world.run(128)
    assert world.th[0, 0] == pytest.approx(-math.pi / 2, abs=1e-9)


def test_a_pivot_turns_about_a_rear_leg_not_the_centre():
    world = one_robot()
    world.attach(Scripted([75, 0]))
    world.run(256)
    moved = math.hypot(world.x[0, 0], world.y[0, 0])
    leg = 16.5
    # half a turn about a point 16.5 mm from the centre moves the centre by 2 * 16.5 mm
    assert moved == pytest.approx(2 * leg, rel=1e-6)


def test_motor_values_outside_the_band_do_not_move():
    for value in (60, 67, 91, 255):  # effects 0, 0.47, 2.07, 13: outside [0.5, 2]
        world = one_robot()
        world.attach(Scripted([value, value]))
        world.run(31)
        assert (world.x[0, 0], world.y[0, 0], world.th[0, 0]) == (0.0, 0.0, 0.0)


def test_kilobot_preset_has_spread_around_10_mm_per_second():
    world = one_robot(preset="kilobot", runs=4, robots=20, heading=math.pi / 2)
    cal = world.calibration
    motors = np.stack([cal[..., 2], cal[..., 3]], axis=-1)
    world.attach(Scripted(motors))
    world.run(31)
    step = np.hypot(
        world.x - world.x.mean(axis=1, keepdims=True) * 0 - (np.arange(20) * 100.0 - 950.0), world.y
    )
    assert 8.0 < step.mean() < 12.0
    assert step.std() > 0.5  # every robot has its own speed
    assert np.abs(world.th - math.pi / 2).max() > 1e-4  # and its own drift


def test_an_imbalanced_straight_pair_steers_by_the_robots_steer_and_can_cancel_its_drift():
    from sim_backend.world.motion import DRIFT, STEER

    world = one_robot(robots=2, heading=math.pi / 2)
    world.profiles[0, :, DRIFT] = math.radians(0.5) / 31  # drifts left at effect 1
    world.profiles[0, :, STEER] = math.radians(2.0) / 31  # per unit of effect left - right
    # thesis preset: offset 60, slope 15. Robot 0 balanced (effect 1 and 1), robot 1 with the
    # right motor 0.2 stronger: 0.4 deg/s of steering to the right cancels most of the drift.
    world.attach(Scripted([[75, 75], [75, 78]]))
    world.run(31 * 10)
    assert world.th[0, 0] - math.pi / 2 == pytest.approx(math.radians(5.0), rel=1e-6)
    right_effect = (78 - 60) / 15  # uint8 motor values: 78 -> effect 1.2
    expected = 0.5 * (1 + right_effect) / 2 + 2.0 * (1 - right_effect)
    assert world.th[0, 1] - math.pi / 2 == pytest.approx(math.radians(expected * 10), rel=1e-6)
    assert abs(world.th[0, 1] - math.pi / 2) < abs(world.th[0, 0] - math.pi / 2) / 3


def test_a_uniform_spread_draws_speed_and_pivot_factors_in_its_band():
    def world(shape):
        motion = MotionConfig(speed_spread=0.3, turn_spread=0.3, spread_shape=shape)
        return World(WorldConfig(robots=400, motion=motion, seed=3), runs=2)

    uniform, normal = world("uniform"), world("normal")
    nominal = World(WorldConfig(robots=400, seed=3), runs=2)
    for column in (TURN_L, TURN_R, SPEED):
        factor = uniform.profiles[..., column] / nominal.profiles[..., column]
        assert factor.min() >= 0.7 - 1e-12 and factor.max() <= 1.3 + 1e-12
        assert factor.min() < 0.72 and factor.max() > 1.28  # the band is filled ...
        assert np.histogram(factor, bins=3, range=(0.7, 1.3))[0].min() > 200  # ... evenly
    # The same random numbers are drawn: the swarm starts where the normal spread's does.
    np.testing.assert_array_equal(uniform.x, normal.x)
    np.testing.assert_array_equal(uniform.y, normal.y)

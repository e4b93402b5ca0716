"""Light: fields, integer readings, clamping, sensor noise, image light maps."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from sim_backend.world.config import ArenaConfig, LightConfig, WorldConfig
from sim_backend.world.errors import FieldError
from sim_backend.world.light import (
    LightField,
    image_field,
    parabolic,
    quantise_array,
    rastrigin,
    rastrigin_minima,
)
from sim_backend.world.world import World
from tests.sim_backend.world.helpers import Scripted


def readings(poses, field=None, arena=(2000.0, 2000.0), **light):
    config = WorldConfig(
        robots=len(poses),
        arena=ArenaConfig(width_mm=arena[0], height_mm=arena[1]),
        light=LightConfig(**light),
    )
    world = World(config, poses=np.asarray(poses, float), field=field)
    world.attach(Scripted([0, 0]))
    world.step()
    return world.light[0]


def test_parabolic_readings_are_truncated_integers():
    got = readings([[100, 0, 0], [31.6, 0, 0], [300, 400, 0], [-60, -80, 0]])
    assert got.tolist() == [10, 0, 250, 10]  # 10.0, 0.9986, 250.0, 10.0


def test_readings_clamp_at_1023():
    got = readings([[900, 900, 0], [0, 0, 0]])  # (900^2 + 900^2) / 1000 = 1620
    assert got.tolist() == [1023, 0]
    assert quantise_array(np.array([-3.2, 0.2, 1022.9, 5000.0])).tolist() == [0, 0, 1022, 1023]


def test_sensor_offset_reads_ahead_of_the_centre():
    assert readings([[100, 0, 0]], sensor_offset_mm=10.0).tolist() == [12]  # 110^2 / 1000 = 12.1


def test_sensor_noise_is_gaussian_around_the_field():
    poses = np.column_stack([np.arange(-10, 10) * 40.0, np.full(20, 300.0), np.zeros(20)])
    config = WorldConfig(
        robots=20, arena=ArenaConfig(width_mm=2000, height_mm=2000), light=LightConfig(noise_sd=5.0)
    )
    world = World(config, runs=50, poses=poses)
    world.attach(Scripted([0, 0]))
    world.step()
    error = world.light - np.trunc(world.true_light())
    assert abs(error.mean()) < 0.5 and error.std() == pytest.approx(5.0, rel=0.1)


def test_rastrigin_has_nine_minima_global_at_the_centre():
    minima = rastrigin_minima()
    values = rastrigin(minima[:, 0], minima[:, 1])
    assert values[0] == pytest.approx(0.0)
    assert np.allclose(values[1:5], values[1]) and np.allclose(values[5:], values[5])
    assert values[0] < values[1] < values[5]
    for x, y in minima:  # each is a local minimum
        around = rastrigin(x + np.array([3, -3, 0, 0]), y + np.array([0, 0, 3, -3]))
        assert (around > rastrigin(x, y)).all()


def test_a_python_callable_field():
    field = LightField(function=lambda x, y: 500 + x, arena_mm=(2000.0, 2000.0))
    assert readings([[100, 0, 0], [-600, 0, 0]], field=field).tolist() == [600, 0]


def test_an_image_light_map_stretched_over_the_arena():
    image = np.zeros((2, 2), np.uint8)
    image[0, 1] = 255  # top-right quadrant bright
    field = image_field(image, (2000.0, 2000.0))
    got = readings([[500, 500, 0], [-500, 500, 0], [500, -500, 0]], field=field)
    assert got.tolist() == [1023, 0, 0]


def test_a_callable_field_runs_the_built_in_controllers_stepwise():
    from sim_backend.controllers.pvm import PVMConfig, PVMController

    field = LightField(function=lambda x, y: np.hypot(x, y) / 2, arena_mm=(1113.0, 889.0))
    world = World(WorldConfig(robots=6, seed=1), runs=2, field=field)
    world.attach(PVMController(PVMConfig(algorithm="cpvm")))
    world.run(40)  # no compiled path for a Python field: stepped tick by tick
    assert world.tick == 40
    expected = quantise_array(field.values(world.x, world.y))
    # read at the start of the last tick; robots moved less than a light unit since
    assert np.abs(world.light.astype(int) - expected).max() <= 1


@given(
    shapes=hnp.mutually_broadcastable_shapes(num_shapes=2, max_dims=3, max_side=4),
    kind=st.sampled_from(["parabolic", "rastrigin"]),
    seed=st.integers(0, 2**16),
)
def test_field_values_broadcast_x_and_y_like_numpy(shapes, kind, seed):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-500, 500, shapes.input_shapes[0])
    y = rng.uniform(-400, 400, shapes.input_shapes[1])
    expected = (parabolic if kind == "parabolic" else rastrigin)(*np.broadcast_arrays(x, y))
    got = LightField(kind=kind).values(x, y)
    assert got.shape == shapes.result_shape
    assert np.allclose(got, expected)


def test_field_values_of_a_slice_and_a_scalar_read_only_the_slice():
    x = np.array([100.0, 200.0, 300.0, 400.0, 500.0])
    assert LightField().values(x[:3], 0.0).tolist() == [10.0, 40.0, 90.0]
    assert LightField().values(x[::2], x[::2] * 0).tolist() == [10.0, 90.0, 250.0]
    callable_field = LightField(function=lambda x, y: x + y)
    assert callable_field.values(1.0, x[:2]).tolist() == [101.0, 201.0]


def test_field_values_of_shapes_that_do_not_broadcast_are_refused():
    with pytest.raises(FieldError, match=r"x of shape \(3,\) and y of shape \(2,\)"):
        LightField().values(np.zeros(3), np.zeros(2))

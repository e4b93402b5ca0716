"""Harder events: moving and appearing wells, Rosenbrock's valley, obstacles in the arena."""

import numpy as np
import pytest
from pydantic import ValidationError

from sim_backend.world.config import (
    ArenaConfig,
    EventConfig,
    LightConfig,
    RosenbrockConfig,
    WorldConfig,
)
from sim_backend.world.world import World, load_light_field
from tests.sim_backend.world.helpers import Scripted

SQUARE = EventConfig(
    path_mm=((0.0, 0.0), (300.0, 0.0), (300.0, 400.0)), speed_mm_s=10.0, appear_s=5.0
)


def field_of(**light):
    return load_light_field(WorldConfig(light=LightConfig(**light)))


def test_a_moving_well_follows_its_path_at_its_speed():
    field = field_of(field="moving", events=[SQUARE])
    # before it appears it waits at the start (and is not active); 10 mm/s from t = 5 s
    cases = {0.0: (0, 0), 5.0: (0, 0), 20.0: (150, 0), 35.0: (300, 0), 55.0: (300, 200)}
    for t, centre in cases.items():
        got, active = field.event_positions(t)
        assert got[0] == pytest.approx(centre), t
        assert active[0] == (t >= 5.0)
    assert field.event_positions(500.0)[0][0] == pytest.approx((300, 400))  # stays at the end
    # the field is the well (d^2 / 1000) around the centre at that time, 1023 before it is
    assert field.values(np.array([300.0, 400.0]), np.array([200.0, 200.0]), 55.0) == (
        pytest.approx([0.0, 10.0])
    )
    assert field.values(0.0, 0.0, 1.0) == 1023.0


def test_a_looping_well_comes_back_along_the_closing_side():
    event = SQUARE.model_copy(update=dict(loop=True, appear_s=0.0))
    field = field_of(field="moving", events=[event])
    # path 300 + 400 + 500 (closing side) = 1200 mm: at 95 s it is 950 mm on, 250 mm up the
    # closing side (from (300, 400) back towards the origin)
    got = field.event_positions(95.0)[0][0]
    assert got == pytest.approx((300 - 0.5 * 300, 400 - 0.5 * 400))
    assert field.event_positions(120.0)[0][0] == pytest.approx((0, 0))


def test_events_appear_and_die_and_the_field_is_the_lowest_active_well():
    first = EventConfig(path_mm=((-200.0, 0.0),), die_s=100.0)
    second = EventConfig(path_mm=((200.0, 0.0),), appear_s=50.0)
    field = field_of(field="events", events=[first, second])
    x = np.array([-200.0, 200.0, 0.0])
    assert field.values(x, 0.0, 10.0) == pytest.approx([0.0, 160.0, 40.0])
    assert field.values(x, 0.0, 60.0) == pytest.approx([0.0, 0.0, 40.0])
    assert field.values(x, 0.0, 100.0) == pytest.approx([160.0, 0.0, 40.0])  # first died
    assert field.minima(10.0).tolist() == [[-200.0, 0.0]]
    assert field.minima(100.0).tolist() == [[200.0, 0.0]]


def test_the_robots_read_the_well_where_it_is_at_the_tick():
    config = WorldConfig(
        robots=1,
        light=LightConfig(
            field="moving", events=[EventConfig(path_mm=((0, 0), (500, 0)), speed_mm_s=31.0)]
        ),
    )
    world = World(config, poses=np.array([[100.0, 0.0, 0.0]]))
    controller = Scripted([0, 0])
    world.attach(controller)
    world.run(11)  # tick k: the well at k mm, the robot at 100 mm reads (100 - k)^2 / 1000
    got = [int(s.light[0, 0]) for s in controller.received]
    assert got == [int((100 - k) ** 2 / 1000) for k in range(11)]
    assert world.true_light()[0, 0] == pytest.approx((100 - 11) ** 2 / 1000)


def test_rosenbrock_values_and_minimum():
    field = field_of(
        field="rosenbrock", rosenbrock=RosenbrockConfig(b=100.0, unit_mm=200.0, gain=10.0)
    )
    x = np.array([200.0, 0.0, 200.0, -200.0])
    y = np.array([200.0, 0.0, 0.0, 200.0])
    # gain 10 x ((1 - u)^2 + 100 (v - u^2)^2)
    assert field.values(x, y) == pytest.approx([0.0, 10.0, 1000.0, 40.0])
    assert field.minima().tolist() == [[200.0, 200.0]]


WALL = (-20.0, -200.0, 20.0, 200.0)


def walled_world(poses, motors, obstacles=(WALL,)):
    config = WorldConfig(
        robots=len(poses),
        arena=ArenaConfig(width_mm=1000, height_mm=1000, obstacles=obstacles),
        comms={"radius_mm": 150.0},
    )
    world = World(config, poses=np.asarray(poses, float))
    controller = Scripted(motors)
    world.attach(controller)
    return world, controller


def test_an_obstacle_stops_a_robot_driving_straight_at_it():
    blocked, _ = walled_world([[-200.0, 0.0, 0.0]], [75, 75])
    free, _ = walled_world([[-200.0, 0.0, 0.0]], [75, 75], obstacles=())
    for world in (blocked, free):
        world.run(31 * 60)  # a minute towards the wall at x = -20
    assert blocked.x[0, 0] == pytest.approx(-20.0 - 16.5, abs=1e-6)  # body against the wall
    assert free.x[0, 0] > 100.0  # without the wall it drives on past it


def senders_heard(poses, obstacles):
    """Which robot heard which (receiver, sender) over 40 ticks, from the uid in byte 0."""
    world, controller = walled_world(poses, [0, 0], obstacles)
    world.run(40)
    heard = np.zeros((len(poses), len(poses)), bool)
    for s in controller.received:
        for i in range(len(poses)):
            for k in range(s.inbox_count[0, i]):
                heard[i, s.inbox_data[0, i, k, 0]] = True
    return heard


def test_an_obstacle_blocks_messages_through_it_but_not_around_it():
    # 0 and 1 face each other across the wall, 80 mm apart; 2 is beside 0 on its side
    poses = [[-40.0, 0.0, 0.0], [40.0, 0.0, 0.0], [-40.0, 60.0, 0.0]]
    assert senders_heard(poses, ()).sum() == 6  # in range of each other: all hear all
    heard = senders_heard(poses, (WALL,))
    assert heard.tolist() == [
        [False, False, True],  # 0 hears 2 only
        [False, False, False],  # 1 hears no one: the wall is in the way of both
        [True, False, False],
    ]


def test_random_placement_keeps_off_the_obstacles():
    obstacle = (-300.0, -300.0, 300.0, 300.0)
    config = WorldConfig(
        robots=30, arena=ArenaConfig(width_mm=1000, height_mm=1000, obstacles=[obstacle])
    )
    world = World(config, runs=3)
    inside_x = np.abs(world.x) < 300 + 16.5
    inside_y = np.abs(world.y) < 300 + 16.5
    assert not (inside_x & inside_y).any()


@pytest.mark.parametrize(
    "arena, message",
    [
        ({"obstacles": [[500, 0, 700, 100]]}, "outside the arena"),
        ({"obstacles": [[10, 0, 0, 100]]}, "x_min < x_max"),
    ],
)
def test_bad_obstacles_are_refused_in_one_line(arena, message):
    with pytest.raises(ValidationError, match=message):
        WorldConfig.model_validate({"arena": arena})


def test_bad_events_are_refused():
    with pytest.raises(ValidationError, match="greater than or equal to 0"):
        EventConfig(speed_mm_s=-1.0)
    with pytest.raises(ValidationError, match="must be after appear_s"):
        EventConfig(appear_s=10.0, die_s=5.0)
    with pytest.raises(ValidationError, match="outside the arena"):
        WorldConfig.model_validate({"light": {"events": [{"path_mm": [[0, 0], [900, 0]]}]}})

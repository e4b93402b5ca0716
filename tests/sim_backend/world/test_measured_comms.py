"""The measured message model: reception falls with distance, estimates saturate near 100 mm."""

import numpy as np
import pytest

from sim_backend.world.comms import measured_reception
from sim_backend.world.config import ArenaConfig, CommsConfig, WorldConfig
from sim_backend.world.world import World
from tests.sim_backend.world.helpers import Scripted

PERIOD = 16


def pair(distance, runs=1, **comms):
    config = WorldConfig(
        robots=2,
        arena=ArenaConfig(width_mm=1000, height_mm=1000),
        comms=CommsConfig(comm_model="measured", **comms),
    )
    world = World(config, runs=runs, poses=np.array([[0.0, 0.0, 0.0], [distance, 0.0, 0.0]]))
    controller = Scripted([0, 0])
    world.attach(controller)
    return world, controller


def reception_share(distance, slots=60, runs=40, **comms):
    world, controller = pair(distance, runs=runs, **comms)
    world.run(PERIOD * slots + 1)
    got = sum(int(s.inbox_count.sum()) for s in controller.received)
    return got / (runs * 2 * slots), runs * 2 * slots


@pytest.mark.parametrize(
    ("distance", "expected"),
    [(50.0, 0.96), (100.0, 0.92), (141.4, 0.78), (145.7, 0.40), (170.0, 0.0)],
)
def test_reception_follows_the_measured_curve(distance, expected):
    share, offered = reception_share(distance)
    assert abs(share - expected) <= 4 * np.sqrt(max(expected * (1 - expected), 1e-4) / offered)


def test_reception_reaches_past_the_disc_radius_and_msg_success_still_applies():
    share, offered = reception_share(120.0)  # beyond the disc's 70 mm
    assert share > 0.8
    half, offered = reception_share(50.0, msg_success=0.5)
    assert abs(half - 0.48) <= 4 * np.sqrt(0.48 * 0.52 / offered)


def test_the_curve_falls_with_distance_and_ends():
    d = np.linspace(0.0, 200.0, 401)
    p = np.array([measured_reception(v) for v in d])
    assert np.all(np.diff(p) <= 1e-12) and p[0] == pytest.approx(0.96)
    assert measured_reception(100.0) == pytest.approx(0.92)
    assert p[d >= 160.0].max() == 0.0


@pytest.mark.parametrize(("distance", "estimate"), [(60.0, 60), (90.0, 87), (140.0, 99)])
def test_distance_estimates_saturate_near_100_mm(distance, estimate):
    world, controller = pair(distance, runs=4)
    world.run(PERIOD * 6 + 1)
    seen = {
        int(s.inbox_distance[r, i, 0])
        for s in controller.received
        for r in range(4)
        for i in range(2)
        if s.inbox_count[r, i]
    }
    assert seen == {estimate}


def test_the_disc_model_stays_the_default():
    assert CommsConfig().comm_model == "disc"

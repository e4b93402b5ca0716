"""Messages: range, per-reception loss, distance noise, message period, CRC-valid payloads."""

import numpy as np
import pytest

from ohc_protocol.crc import message_crc
from sim_backend.world.config import ArenaConfig, CommsConfig, WorldConfig
from sim_backend.world.world import World
from tests.sim_backend.world.helpers import Scripted


def pair_world(distance, runs=1, **comms):
    config = WorldConfig(
        robots=2, arena=ArenaConfig(width_mm=1000, height_mm=1000), comms=CommsConfig(**comms)
    )
    poses = np.array([[0.0, 0.0, 0.0], [distance, 0.0, 0.0]])
    world = World(config, runs=runs, poses=poses)
    controller = Scripted([0, 0])
    world.attach(controller)
    return world, controller


def receptions(controller):
    return np.stack([s.inbox_count for s in controller.received])  # (ticks, runs, robots)


def test_messages_arrive_every_16_ticks_within_range():
    world, controller = pair_world(69.0)
    world.run(16 * 20 + 1)
    counts = receptions(controller)[1:, 0, :]  # tick 0 has nothing to send yet
    assert counts.sum(axis=0).tolist() == [20, 20]
    ticks = np.flatnonzero(counts[:, 1]) + 1
    assert np.all(np.diff(ticks) == 16)


def test_no_message_beyond_the_radius():
    world, controller = pair_world(70.5)
    world.run(100)
    assert receptions(controller).sum() == 0


def test_reception_loss_follows_msg_success():
    world, controller = pair_world(50.0, runs=40, msg_success=0.8)
    world.run(16 * 50 + 1)
    got = receptions(controller).sum()
    offered = 40 * 2 * 50
    assert abs(got / offered - 0.8) < 4 * np.sqrt(0.8 * 0.2 / offered)


def test_distance_estimates_are_noisy_integers_never_below_33():
    world, controller = pair_world(50.0, runs=40, distance_noise_mm=10.0)
    world.run(16 * 40 + 1)
    counts = receptions(controller)
    dist = np.concatenate(
        [s.inbox_distance[c > 0][:, 0] for s, c in zip(controller.received, counts, strict=True)]
    )
    assert dist.dtype == np.int16 and dist.min() >= 33
    assert dist.mean() == pytest.approx(49.5, abs=1.0)  # truncation takes half a mm
    assert dist.std() == pytest.approx(10.0, rel=0.1)


def test_distance_without_noise_is_exact():
    world, controller = pair_world(50.7)
    world.run(40)
    counts = receptions(controller)
    seen = {
        int(s.inbox_distance[0, i, 0])
        for s, c in zip(controller.received, counts, strict=True)
        for i in range(2)
        if c[0, i]
    }
    assert seen == {50}


def test_received_messages_are_kilolib_messages_with_valid_crc():
    world, controller = pair_world(40.0)
    checked = 0
    for _ in range(40):
        world.step()
        for i in range(2):
            if world.inbox_count[0, i]:
                data = bytes(world.inbox_data[0, i, 0])
                assert data[0] == 1 - i  # the sender's uid
                assert data[1] == (world.tick - 2) & 255  # sent from the message set a tick before
                assert int(world.inbox_crc[0, i, 0]) == message_crc(
                    data, int(world.inbox_type[0, i, 0])
                )
                checked += 1
    assert checked >= 4  # each robot sends 2 or 3 times in 40 ticks


@pytest.mark.parametrize("robots", [30, 150])  # all-pairs scan and spatial grid
def test_every_robot_in_range_hears_every_transmitter_and_no_other(robots):
    config = WorldConfig(
        robots=robots,
        arena=ArenaConfig(width_mm=700, height_mm=600),
        comms=CommsConfig(inbox_size=64),
        seed=5,
    )
    world = World(config)
    controller = Scripted([0, 0])  # standing still: positions are fixed
    world.attach(controller)
    world.run(33)
    x, y = world.x[0], world.y[0]
    d = np.hypot(x[:, None] - x[None, :], y[:, None] - y[None, :])
    in_range = (d < 70.0) & ~np.eye(robots, dtype=bool)
    for tick in range(1, 33):
        sending = (tick - world.phase[0]) % 16 == 0
        expected = (in_range & sending[None, :]).sum(axis=1)
        assert controller.received[tick].inbox_count[0].tolist() == expected.tolist(), tick
    assert in_range.any()

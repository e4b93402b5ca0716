"""The batched ensemble with a lab's profiles: each profiled robot hears as it was measured
(its reception curve, its distance estimate's bias and spread), the others by the world's
model; and every run of a world can hear and see with its own noise."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.profiles import DistanceProfile, MessageModel, Provenance, RobotProfile
from sim_backend.world import packing as pk
from sim_backend.world.config import ArenaConfig, LightConfig, WorldConfig
from sim_backend.world.world import World
from station.procedures.trials.ensemble import measure_robots
from tests.sim_backend.world.helpers import Scripted

DISTANCE_MM = 60.0
BIAS_MM = 18.0
RECEPTION = 0.5


def measured(uid: int) -> RobotProfile:
    """A profile whose message model hears half the messages and over-estimates by 18 mm."""
    bins = (35.0, 45.0, 55.0, 65.0, 75.0)
    model = MessageModel(
        distance_mm=bins,
        reception=(RECEPTION,) * len(bins),
        bias_mm=(BIAS_MM,) * len(bins),
        spread_mm=(2.0,) * len(bins),
        samples=(100,) * len(bins),
    )
    provenance = Provenance(measured_at="2026-01-01T00:00:00+00:00")
    return RobotProfile(
        uid=uid, distance=DistanceProfile(message_model=model, provenance=provenance)
    )


def heard(world: World, controller: Scripted, ticks: int) -> tuple[np.ndarray, list[np.ndarray]]:
    """Messages heard per robot (runs summed) and each robot's distance estimates."""
    world.run(ticks)
    counts = np.stack([s.inbox_count for s in controller.received])  # (ticks, runs, robots)
    estimates = [
        np.concatenate([s.inbox_distance[..., robot, 0][c[..., robot] > 0]
                        for s, c in zip(controller.received, counts, strict=True)])
        for robot in range(world.robots)
    ]  # fmt: skip
    return counts.sum(axis=(0, 1)), estimates


def test_a_profiled_robots_distance_bias_and_reception_show_up_in_the_simulated_runs():
    config = WorldConfig(robots=2, arena=ArenaConfig(width_mm=600, height_mm=600))
    poses = np.array([[0.0, 0.0, 0.0], [DISTANCE_MM, 0.0, 0.0]])
    world = World(config, runs=30, poses=poses, uids=np.array([7, 9]))
    assert measure_robots(world, {9: measured(9)}, seed=1).tolist() == [9]
    controller = Scripted([0, 0])
    world.attach(controller)
    count, estimates = heard(world, controller, 16 * 40 + 1)
    sent = 30 * 40  # each robot sends 40 messages per run
    assert count[0] == sent  # uid 7: no profile, the world's model (every message, no bias)
    assert np.mean(estimates[0]) == pytest.approx(DISTANCE_MM - 0.5, abs=0.6)
    assert count[1] / sent == pytest.approx(RECEPTION, abs=4 * np.sqrt(0.25 / sent))
    assert np.mean(estimates[1]) == pytest.approx(DISTANCE_MM + BIAS_MM - 0.5, abs=0.6)
    assert np.std(estimates[1]) == pytest.approx(2.0, rel=0.25)


def test_a_profiled_robot_hears_as_far_as_its_curve_goes_not_the_worlds_radius():
    config = WorldConfig(robots=2, arena=ArenaConfig(width_mm=600, height_mm=600))
    world = World(config, runs=20, poses=np.array([[0.0, 0.0, 0.0], [80.0, 0.0, 0.0]]))
    measure_robots(world, {1: measured(1)}, seed=1)
    assert world.wp[pk.W_REACH] == pytest.approx(85.0)  # the curve's end: 75 + 10 mm
    controller = Scripted([0, 0])
    world.attach(controller)
    count, _ = heard(world, controller, 16 * 40 + 1)
    sent = 20 * 40
    assert count[0] == 0  # 80 mm: past the world's 70 mm disc
    assert count[1] / sent == pytest.approx(0.25, abs=4 * np.sqrt(0.25 * 0.75 / sent))


def test_each_run_of_a_world_reads_light_with_its_own_noise():
    config = WorldConfig(robots=3, light=LightConfig(noise_sd=0.0))
    world = World(config, runs=3)
    world.senses[:, :, pk.S_LIGHT_NOISE] = np.array([0.0, 5.0, 40.0])[:, None]
    controller = Scripted(np.zeros((3, 2)), transmit=False)
    world.attach(controller)
    world.run(200)
    light = np.stack([s.light for s in controller.received[1:]]).astype(float)  # still robots
    spread = light.std(axis=0).mean(axis=1)  # per run
    assert spread[0] == 0.0
    assert spread[1] == pytest.approx(5.0, rel=0.3)
    assert spread[2] == pytest.approx(40.0, rel=0.3)

"""Kilombo's formations placed as its distribution.c places them, from a kilombo.json's own
display size and seed, overlaps included; its bots file; glibc's rand() behind them."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from sim_backend.world.config import ConfigError, FormationConfig, WorldConfig
from sim_backend.world.glibc_rand import rand_draws
from sim_backend.world.kilombo import load_kilombo, load_kilombo_bots
from sim_backend.world.kilombo_formation import kilombo_poses
from sim_backend.world.world import World


def write(tmp_path, name, data) -> str:
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return str(path)


def pair_distances(poses) -> np.ndarray:
    d = np.hypot(*(poses[:, None, :2] - poses[None, :, :2]).transpose(2, 0, 1))
    return d[np.triu_indices(len(poses), 1)]


def test_glibc_rand_gives_glibcs_published_sequences():
    assert rand_draws(1, 3).tolist() == [1804289383, 846930886, 1681692777]
    assert rand_draws(0, 3).tolist() == rand_draws(1, 3).tolist()  # srand(0) is srand(1)
    assert rand_draws(42, 2).tolist() == [71876166, 708592740]


def test_random_is_integer_coordinates_in_a_100_mm_box_after_the_phase_draws():
    poses = kilombo_poses("random", 30, 7)
    draws = rand_draws(7, 4 * 30)[30:].reshape(30, 3)  # 30 phase draws come first
    assert poses[:, 0].tolist() == (draws[:, 0] % 100 - 50).tolist()
    assert poses[:, 1].tolist() == (draws[:, 1] % 100 - 50).tolist()
    compass = 2 * math.pi * draws[:, 2].astype(np.float32) / np.float32(2**31)
    heading = np.angle(np.exp(1j * (math.pi / 2 - compass)))  # Kilombo's compass to ours
    assert np.allclose(np.angle(np.exp(1j * (poses[:, 2] - heading))), 0, atol=1e-6)
    assert (
        pair_distances(poses).min() < 34.0
    )  # they start overlapping: Kilombo's contacts part them


def test_a_kilombo_json_random_formation_is_kilombos_from_its_display_and_seed(tmp_path):
    path = write(
        tmp_path, "kilombo.json", {"nBots": 40, "randSeed": 5, "displayWidth": 800, "GUI": 0}
    )
    world_config = load_kilombo(path).world
    formation = world_config.formation
    assert (formation.kind, formation.placement, formation.box_mm) == (
        "random",
        "kilombo",
        (160, 100),
    )
    world = World(world_config, runs=2)
    first = np.column_stack([world.x[0], world.y[0]])
    assert np.array_equal(first, kilombo_poses("random", 40, 5, (160, 100))[:, :2])
    assert np.all(
        (first[:, 0] >= -80) & (first[:, 0] < 80) & (first[:, 1] >= -50) & (first[:, 1] < 50)
    )
    assert np.array_equal(
        world.x[1], kilombo_poses("random", 40, 6, (160, 100))[:, 0]
    )  # run 1: seed + 1
    smaller = write(tmp_path, "small.json", {"nBots": 3, "distributePercent": 0.1})
    assert load_kilombo(smaller).world.formation.box_mm == (50, 50)


def test_line_and_rline_are_kilombos_spacings_facing_along_x():
    line = kilombo_poses("line", 5, 0)
    assert line[:, 0].tolist() == [-160, -100, -40, 20, 80]  # 60 i - 40 (n - 1)
    assert line[:, 1].tolist() == [0] * 5 and np.allclose(line[:, 2], 0)
    rline = kilombo_poses("rline", 5, 0)
    assert rline[:, 0].tolist() == [90, 40, -10, -60, -110]  # 50 (n - i) - 40 (n - 1)


def test_pile_rings_around_a_centre_robot_without_overlap():
    pile = kilombo_poses("pile", 20, 0)
    radius = np.hypot(pile[:, 0], pile[:, 1])
    assert radius[0] == 0
    ring = 2 * 22.1 + 22.1 / 3  # 2 b + b/3, b = 1.3 x 17 mm
    assert np.allclose(radius[1:8], ring, atol=1e-4)  # (int)(pi R / b) = 7 on the first ring
    assert np.allclose(radius[8:20], 2 * ring, atol=1e-4)  # 14 room on the second
    assert pair_distances(pile).min() > 34.0
    random_pile = kilombo_poses("random_pile", 20, 3)
    assert np.array_equal(random_pile[:, :2], pile[:, :2])
    assert not np.allclose(random_pile[:, 2], pile[:, 2])
    ellipse = kilombo_poses("ellipse", 20, 0)
    assert ellipse[1, 1] == pytest.approx(0.75 * (2 * 25.5 + 25.5 / 3), abs=1e-4)  # y at 3/4


def test_circle_is_one_ring_with_robot_0_on_y_facing_45_degrees_off_its_radius():
    circle = kilombo_poses("circle", 12, 0)
    radius = 12 * 1.8 * 17 / math.pi
    assert np.allclose(np.hypot(circle[:, 0], circle[:, 1]), radius, atol=1e-4)
    assert circle[0, :2] == pytest.approx((0.0, radius), abs=1e-4)
    assert circle[0, 2] == pytest.approx(3 * math.pi / 4)  # compass -pi/4


def test_the_stations_own_placement_is_unchanged_for_other_worlds():
    world = World(WorldConfig(robots=25, seed=3))
    assert pair_distances(np.column_stack([world.x[0], world.y[0]])).min() >= 33.0 - 1e-6
    assert np.abs(world.x).max() > 100  # spread over the arena, not Kilombo's box
    with pytest.raises(ValueError, match="Kilombo's"):
        FormationConfig(kind="ellipse")


def test_a_bots_file_gives_the_robots_and_their_poses(tmp_path):
    settings = write(tmp_path, "kilombo.json", {"nBots": 30, "formation": "line"})
    states = [
        {"ID": 0, "x_position": 10.0, "y_position": -5.0, "direction": 0.0, "state": {}},
        {"ID": 1, "x_position": 30.0, "y_position": -5.0, "direction": math.pi / 2},
    ]
    bots = write(tmp_path, "bots.json", {"ticks": 0, "bot_states": states})
    world_config = load_kilombo(settings, bots=bots).world
    assert world_config.robots == 2
    world = World(world_config, runs=2)  # the two start 20 mm apart: overlapping, as given
    assert world.x[1].tolist() == [10.0, 30.0] and world.y[0].tolist() == [-5.0, -5.0]
    assert world.th[0] == pytest.approx([math.pi / 2, 0.0])  # compass 0 is +y, pi/2 is +x
    assert load_kilombo_bots(bots)[1] == pytest.approx((30.0, -5.0, 0.0))
    states[1]["ID"] = 5
    bad = write(tmp_path, "bad.json", {"bot_states": states})
    with pytest.raises(ConfigError, match=r"bad.json: bot_states\[1\]: ID 5"):
        load_kilombo(settings, bots=bad)
    with pytest.raises(ConfigError, match="bot_states"):
        load_kilombo(settings, bots=write(tmp_path, "empty.json", {"bots": []}))

"""World configuration from TOML, formations, and the kilombo.json import."""

import json

import numpy as np
import pytest

from sim_backend.controllers.pvm import PVMConfig, PVMController
from sim_backend.world.config import (
    CommsConfig,
    ConfigError,
    ContactConfig,
    FormationConfig,
    MotionConfig,
    WorldConfig,
    load_world_config,
)
from sim_backend.world.errors import FormationError
from sim_backend.world.formation import initial_poses
from sim_backend.world.kilombo import kilombo_settings, load_kilombo
from sim_backend.world.motion import motion_figures
from sim_backend.world.rules import apply_preset, resolve_rules
from sim_backend.world.world import World


def test_world_from_toml(tmp_path):
    path = tmp_path / "world.toml"
    path.write_text(
        '[world]\nrobots = 12\nseed = 4\n[world.comms]\nmsg_success = 0.8\n[world.motion]\npreset = "kilobot"\n'
    )
    config = load_world_config(path)
    assert (config.robots, config.seed, config.comms.msg_success, config.motion.preset) == (
        12,
        4,
        0.8,
        "kilobot",
    )


def test_toml_unknown_key_is_named_with_the_file(tmp_path):
    path = tmp_path / "world.toml"
    path.write_text("[world.comms]\nradius = 70\n")
    with pytest.raises(ConfigError, match=r"world.toml: comms.radius: Extra inputs"):
        load_world_config(path)


def test_toml_wrong_value_is_named(tmp_path):
    path = tmp_path / "world.toml"
    path.write_text("robots = 0\n")
    with pytest.raises(ConfigError, match="robots: Input should be greater than or equal to 1"):
        load_world_config(path)


@pytest.mark.parametrize("kind", ["random", "grid", "line", "pile", "circle"])
def test_formations_have_no_overlap_and_stay_inside(kind):
    config = WorldConfig(robots=25, formation=FormationConfig(kind=kind))
    poses = initial_poses(np.random.default_rng(1), 25, config.arena, config.formation, 33.0)
    assert poses.shape == (25, 3)
    d = np.hypot(*(poses[:, None, :2] - poses[None, :, :2]).transpose(2, 0, 1))
    assert d[np.triu_indices(25, 1)].min() >= 33.0 - 1e-6


def test_overlapping_explicit_poses_are_refused():
    with pytest.raises(FormationError, match="overlap"):
        World(WorldConfig(robots=2), poses=np.array([[0.0, 0.0, 0.0], [20.0, 0.0, 0.0]]))
    with pytest.raises(FormationError, match="robot 1 at .* outside the walls"):
        World(WorldConfig(robots=2), poses=np.array([[0.0, 0.0, 0.0], [550.0, 0.0, 0.0]]))


KILOMBO = {
    "nBots": 40,
    "formation": "pile",
    "randSeed": 17,
    "simulationTime": 120,
    "timeStep": 0.0322,
    "commsRadius": 80,
    "msgSuccessRate": 0.9,
    "distanceNoise": 4.5,
    "distanceCoefficient": 1.1,
    "speed": 8,
    "speedVariation": 0.8,
    "turnRate": 30,
    "turnOffsetVariation": 1.5,
    "turnSlopeVariation": 0.05,
    "pushDisplacement": 0.5,
    "stateFileName": "states.json",
    "stateFileSteps": 100,
    "GUI": 1,
    "showComms": 0,
    "displayWidth": 800,
}


def test_kilombo_import_maps_every_simulation_key(tmp_path):
    path = tmp_path / "kilombo.json"
    path.write_text(json.dumps(KILOMBO))
    imported = load_kilombo(path)
    w = imported.world
    assert (w.robots, w.seed, w.formation.kind) == (40, 17, "pile")
    assert (
        w.comms.radius_mm,
        w.comms.msg_success,
        w.comms.distance_noise_mm,
        w.comms.distance_coefficient,
    ) == (80, 0.9, 4.5, 1.1)
    assert (
        w.motion.speed_mm_s,
        w.motion.turn_deg_s,
        w.motion.offset_spread,
        w.motion.slope_spread,
    ) == (8, 30, 1.5, 0.05)
    assert w.motion.speed_spread == pytest.approx(0.1)
    assert w.contacts.push_displacement == 0.5
    assert (
        imported.duration_s,
        imported.time_step_s,
        imported.state_file,
        imported.state_file_steps,
    ) == (120, 0.0322, "states.json", 100)
    assert imported.ignored_keys == ("GUI", "showComms")
    assert (w.formation.placement, w.formation.box_mm) == ("kilombo", (160, 100))
    assert w.contacts.pair_pushes == 2  # useGrid: Kilombo's default, 1
    World(w)  # the imported world builds


def test_kilombo_unknown_key_is_named_with_a_suggestion(tmp_path):
    path = tmp_path / "kilombo.json"
    path.write_text(json.dumps({"nBots": 5, "comsRadius": 70}))
    with pytest.raises(
        ConfigError,
        match=r"kilombo.json: unknown key 'comsRadius' \(did you mean 'commsRadius'\?\)",
    ):
        load_kilombo(path)


def test_kilombo_wrong_type_is_named(tmp_path):
    path = tmp_path / "kilombo.json"
    path.write_text(json.dumps({"nBots": "thirty"}))
    with pytest.raises(ConfigError, match="kilombo.json: nBots: Input should be a valid integer"):
        load_kilombo(path)


def test_kilombo_bad_json_and_bad_formation(tmp_path):
    path = tmp_path / "kilombo.json"
    path.write_text('{"nBots": 5,')
    with pytest.raises(ConfigError, match="not valid JSON: line 1"):
        load_kilombo(path)
    path.write_text(json.dumps({"formation": "spiral"}))
    with pytest.raises(ConfigError, match="formation: unknown formation 'spiral'"):
        load_kilombo(path)


def test_kilombo_import_runs_under_kilombos_rules_unless_ours_are_asked(tmp_path):
    path = tmp_path / "kilombo.json"
    path.write_text(json.dumps({"nBots": 5, "timeStep": 0.05}))
    imported = load_kilombo(path).world
    assert imported.rules == "kilombo" and imported.time_step_s == 0.05
    ours = load_kilombo(path, rules="station")
    assert ours.world.rules == "station" and ours.world.time_step_s is None
    assert ours.time_step_s == 0.05  # kept as information


def test_the_kilombo_preset_round_trips_through_kilombo_json(tmp_path):
    world = apply_preset(
        WorldConfig(
            robots=12,
            seed=9,
            comms=CommsConfig(msg_success=0.8, distance_noise_mm=5, radius_mm=80),
            motion=MotionConfig(speed_mm_s=8.0, speed_spread=0.125, offset_spread=1.5),
            contacts=ContactConfig(push_displacement=0.5, pair_pushes=1),
            formation=FormationConfig(placement="kilombo", box_mm=(120, 90)),
            time_step_s=0.025,
        ),
        "kilombo",
    )
    path = tmp_path / "kilombo.json"
    path.write_text(json.dumps(kilombo_settings(world, duration_s=30.0)))
    imported = load_kilombo(path)
    assert imported.duration_s == 30.0
    assert resolve_rules(imported.world) == resolve_rules(world)
    assert motion_figures(imported.world.motion) == motion_figures(world.motion)
    a, b = World(world, runs=2), World(imported.world, runs=2)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.profiles, b.profiles)
    assert np.array_equal(a.phase, b.phase) and np.array_equal(a.calibration, b.calibration)
    controllers = [PVMController(PVMConfig(algorithm="s-cpvm")) for _ in range(2)]
    for w, c in zip((a, b), controllers, strict=True):
        w.attach(c)
        w.run(200)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.th, b.th)

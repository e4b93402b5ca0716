"""The harder events through the CLI: moving and appearing wells, Rosenbrock's valley and
obstacles in sim run and swarm-study, their recordings and the success rule of a moving field."""

import numpy as np
import pandas as pd
import pytest

from sim_backend.controllers.pvm import PVMConfig, PVMController
from sim_backend.study.config import Condition, StudyConfig
from sim_backend.study.runner import _final_rows, world_config
from sim_backend.world.config import ArenaConfig
from sim_backend.world.world import World
from station.apps.cli import main
from station.procedures.recording import read_entities
from station.procedures.trials.field import light_field, minimum_distance
from station.procedures.trials.spec import FieldSpec

OBSTACLE = """
[arena]
obstacles = [[-200.0, -150.0, -180.0, 300.0]]
"""
EVENTS = """
[light]
events = [
  { path_mm = [[-300.0, 0.0], [300.0, 0.0]], speed_mm_s = 20.0 },
  { path_mm = [[0.0, 200.0]], appear_s = 2.0, die_s = 4.0 },
]
"""


@pytest.mark.parametrize("field", ["moving", "events", "rosenbrock"])
def test_sim_run_on_each_new_field_records_obstacles_and_events(tmp_path, field):
    world_file = tmp_path / "world.toml"
    world_file.write_text(OBSTACLE + (EVENTS if field == "events" else ""))
    out = tmp_path / field
    args = ["sim", "run", "--out", str(out), "--field", field, "--world", str(world_file)]
    assert main([*args, "--robots", "8", "--duration", "6", "--sample-every", "31"]) == 0
    trajectory = pd.read_parquet(out / "trajectory.parquet")
    inside = trajectory["x_mm"].between(-200 - 16.4, -180 + 16.4) & trajectory["y_mm"].between(
        -150 - 16.4, 300 + 16.4
    )
    assert not inside.any()  # no robot ever overlaps the obstacle
    entities = read_entities(out / "trial.rrd", content="/sim/**")
    boxes = entities["/sim/arena/obstacles"]
    assert np.allclose(boxes.column("Boxes2D:half_sizes").to_pylist()[0], [[10.0, 225.0]])
    assert np.allclose(boxes.column("Boxes2D:centers").to_pylist()[0], [[-190.0, -75.0]])
    if field == "rosenbrock":
        assert "/sim/arena/events" not in entities
        return
    events = entities["/sim/arena/events"].column("Points2D:positions").to_pylist()
    assert len(events) == 7  # one per sample, t = 0 .. 6 s
    if field == "moving":  # the default: from (-300, -150) towards (300, 150) at 1 mm/s
        along = np.array([600.0, 300.0]) / np.hypot(600.0, 300.0)
        for t in (0, 3, 6):
            x, y = np.array([-300.0, -150.0]) + t * along
            assert np.allclose(events[t], [[x, -y]])  # the view's y is down
        return
    # the first well moves at 20 mm/s from (-300, 0); the second is there from 2 s to 4 s
    assert np.allclose(events[3], [[-300 + 20 * 3, 0.0], [0.0, -200.0]])
    assert np.allclose(events[5], [[-300 + 20 * 5, 0.0]])


def test_swarm_study_on_each_new_field_at_small_size(tmp_path):
    for field in ("moving", "events", "rosenbrock"):
        out = tmp_path / field
        args = ["swarm-study", "--out", str(out), "--field", field, "--conditions", "0:1"]
        small = ["--algorithms", "cs-cpvm", "--robots", "8", "--runs", "2"]
        assert main([*args, *small, "--duration", "10"]) == 0
        summary = pd.read_csv(out / "summary.csv")
        assert summary["algorithm"].tolist() == ["cs-cpvm"] and summary["runs"].tolist() == [2]
        text = (out / "summary.md").read_text()
        assert f"# Swarm study: {field} field" in text
        near = "an event active at the end" if field != "rosenbrock" else "the global minimum"
        assert f"successes_near_min are those within 66 mm of {near}" in text


def test_a_moving_field_counts_robots_near_the_event_where_it_is_at_the_end():
    study = StudyConfig(field="moving", robots=3, runs=1, duration_s=100.0, samples=11)
    condition = Condition(distance_noise=0, msg_success=1.0)
    # the default well crosses the arena at 1 mm/s from (-300, -150) towards (300, 150): at
    # 100 s it is 100 mm on; robots at it, 50 mm from it, 70 mm from it (> 66 mm), all more
    # than 66 mm from where it started
    end = np.array([-300.0, -150.0]) + 100.0 * np.array([600.0, 300.0]) / np.hypot(600, 300)
    poses = np.array([[*end, 0.0], [end[0], end[1] + 50, 0.0], [end[0], end[1] - 70, 0.0]])
    world = World(world_config(study, condition), poses=poses)
    controller = PVMController(PVMConfig(algorithm="cs-cpvm"))
    world.attach(controller)
    assert _final_rows(study, "cs-cpvm", condition, world, controller, 0)[
        "near_nearest_min"
    ].tolist() == [False, False, False]  # at the start the well is 100 mm away
    world.steps = world.tick = 3100  # 100 s on, the robots where they are
    rows = _final_rows(study, "cs-cpvm", condition, world, controller, 0)
    assert rows["global_min_mm"].to_numpy() == pytest.approx([0.0, 50.0, 70.0])
    assert rows["near_nearest_min"].tolist() == [True, True, False]


@pytest.mark.parametrize(
    "text, message",
    [
        ("[arena]\nobstacles = [[500.0, 0.0, 700.0, 100.0]]\n", "outside the arena"),
        ("[light]\nevents = [{ speed_mm_s = -1.0 }]\n", "greater than or equal to 0"),
    ],
)
def test_bad_event_and_obstacle_parameters_are_one_line_exit_2(tmp_path, capsys, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    for command in (["sim", "run"], ["swarm-study"]):
        code = main([*command, "--out", str(tmp_path / "o"), "--world", str(path)])
        err = capsys.readouterr().err.strip()
        assert code == 2
        assert message in err and len(err.splitlines()) == 1, err


def test_a_trial_measures_the_distance_to_the_events_active_at_the_time():
    spec = FieldSpec.model_validate(
        {
            "kind": "events",
            "events": [
                {"path_mm": [[0.0, 0.0], [100.0, 0.0]], "speed_mm_s": 10.0, "die_s": 20.0},
                {"path_mm": [[0.0, 300.0]], "appear_s": 5.0},
            ],
        }
    )
    distance = minimum_distance(light_field(spec, ArenaConfig()))
    x, y = np.array([50.0, 0.0, np.nan]), np.array([0.0, 250.0, 0.0])
    assert distance(x, y, 0.0)[:2] == pytest.approx([50.0, 250.0])  # only the first is there
    assert distance(x, y, 5.0)[:2] == pytest.approx([0.0, 50.0])  # it is at 50 mm; both
    assert distance(x, y, 30.0)[:2] == pytest.approx([np.hypot(50, 300), 50.0])  # first died
    assert np.isnan(distance(x, y, 5.0)[2])  # a lost robot stays unknown

"""``kilostation place``: robots driven to a layout with the camera in the loop."""

from __future__ import annotations

import numpy as np
import pytest

from sim_backend.programs import load_registry
from sim_backend.virtual_lab.lab import LiveLabConfig, VirtualLab
from sim_backend.virtual_lab.states import IDLE
from sim_backend.world.config import BODY_DIAMETER_MM, ArenaConfig, FormationConfig, WorldConfig
from sim_backend.world.formation import initial_poses
from station.apps.cli import main
from station.backend.sim import SimBackend
from station.procedures.placement import Arena, layout_targets, place_robots


def rows(out: str) -> dict[int, str]:
    """The result column of the table, by uid."""
    table = [line.split() for line in out.splitlines()[1:]]
    return {int(cells[0]): " ".join(cells[5:]) for cells in table}


def test_place_grid_on_a_sim_swarm_places_every_robot_and_exits_0(capsys):
    status = main(["place", "grid", "--backend", "sim", "--robots", "3", "--seed", "1"])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert rows(captured.out) == {1: "placed", 2: "placed", 3: "placed"}
    assert "3 of 3 robots placed" in captured.err


def test_a_robot_with_dead_motors_is_named_and_the_command_exits_3(tmp_path, capsys):
    config = LiveLabConfig(
        robots=2,
        seed=2,
        time_scale=8.0,
        faults={2: 0.0},
        poses=((-150.0, 0.0, 0.0), (150.0, 0.0, 1.5708)),
    )
    poses = tmp_path / "poses.csv"
    poses.write_text("uid,x_mm,y_mm\n1,-80,0\n2,150,80\n")
    with VirtualLab(config) as lab:
        lab_file = lab.write_description(tmp_path / "lab.json")
        status = main(["place", "poses", "--backend", "virtual", "--lab", str(lab_file),
                       "--poses", str(poses)])  # fmt: skip
    captured = capsys.readouterr()
    assert status == 3, captured.err
    assert rows(captured.out) == {1: "placed", 2: "not responding"}
    assert "robot 2 not responding" in captured.err


def test_clear_corners_moves_only_the_robot_on_a_corner_tag():
    corner = Arena().corner_tags[2]  # top right
    poses = np.array([[corner[0], corner[1], 2.4], [0.0, 0.0, 0.0], [-200.0, 100.0, 1.0]])
    backend = SimBackend(
        WorldConfig(robots=3, seed=4), poses=poses, physical=True, tracked=True, tags=[1, 2, 3]
    )
    with backend:
        result = place_robots(backend, load_registry().get("placement").program, None, Arena())
        x, y, _ = backend.live.poses()
        assert (backend.live.swarm.state == IDLE).all(), "the swarm is left paused"
    assert [r.reason for r in result.robots] == ["placed", "placed", "placed"]
    assert [r.moves for r in result.robots][1:] == [0, 0]
    assert result.robots[0].moves > 0
    assert not Arena().near_corner(np.array([[x[0], y[0]]]))[0]
    assert np.hypot(x[1:] - poses[1:, 0], y[1:] - poses[1:, 1]).max() < 1.0


@pytest.mark.parametrize(
    "argv, words",
    [
        (["grid", "--robots", "30", "--spacing-mm", "300"], "is outside the arena"),
        (["line", "--robots", "4", "--spacing-mm", "20"], "closer than a body"),
        (["circle", "--robots", "40", "--spacing-mm", "80"], "target 7 at (231, 454) mm"),
        (["poses"], "--poses FILE is needed"),
        (["grid", "--poses", "p.csv"], "--poses is for the poses layout"),
        (["hexagon"], "invalid choice"),
        (["grid", "--spacing-mm", "-5"], "--spacing-mm: must be a number of mm > 0"),
    ],
)
def test_a_bad_layout_is_one_line_and_exit_2(argv, words, capsys):
    try:
        status = main(["place", *argv[:1], "--backend", "sim", *argv[1:]])
    except SystemExit as exit:  # argparse's own refusals
        status = exit.code
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and words in err, err


@pytest.mark.parametrize(
    "name, text, words",
    [
        ("p.csv", "uid,x,y\n1,0,0\n", "the header must be uid,x_mm,y_mm[,theta_deg]"),
        ("p.csv", "uid,x_mm,y_mm\n1,0,zero\n", "robot[0].y_mm"),
        ("p.csv", "uid,x_mm,y_mm\n1,0,0\n1,100,0\n", "uid 1 is given more than once"),
        ("p.csv", "uid,x_mm,y_mm\n1,0,0\n2,20,0\n", "uid 1 and uid 2 are 20 mm apart"),
        ("p.csv", "uid,x_mm,y_mm\n1,0,0\n2,500,390\n", "uid 2 at (500, 390) mm is on or near"),
        ("p.toml", "[[robot]]\nuid = 1\nx_mm = 900\ny_mm = 0\n", "uid 1 at (900, 0) mm"),
        ("p.toml", "[[robot]]\nuid = 1\nx = 0\n", "robot[0].x"),
    ],
)
def test_a_bad_poses_file_is_one_line_naming_it_and_exit_2(name, text, words, tmp_path, capsys):
    path = tmp_path / name
    path.write_text(text)
    status = main(["place", "poses", "--backend", "sim", "--poses", str(path)])
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and str(path) in err and words in err, err


def lab_poses(argv: list[str]) -> np.ndarray:
    """The poses a virtual lab started with ``virtual-lab ARGV`` puts its robots at."""
    from station.apps.cli import build_parser
    from station.apps.commands.virtual_lab import _placement

    args = build_parser().parse_args(["virtual-lab", *argv])
    config = LiveLabConfig(robots=args.robots, poses=_placement(args), camera=False)
    with VirtualLab(config) as lab:
        return np.column_stack(lab.live.poses())


def test_virtual_lab_placement_starts_the_robots_exactly_in_the_layout():
    poses = lab_poses(["--robots", "4", "--placement", "grid", "--spacing-mm", "120"])
    expected = layout_targets("grid", 4, Arena(), 120.0).xy
    assert np.allclose(poses[:, :2], expected) and np.allclose(poses[:, 2], 0.0)
    cleared = lab_poses(["--robots", "30", "--seed", "4", "--placement", "clear-corners"])
    assert not Arena().near_corner(cleared[:, :2]).any()
    start = initial_poses(
        np.random.default_rng(4), 30, ArenaConfig(), FormationConfig(), BODY_DIAMETER_MM
    )
    on_corners = Arena().near_corner(start[:, :2])
    assert on_corners.sum() == 3, "seed 4 puts three robots on corner tags"
    assert np.allclose(cleared[~on_corners, :2], start[~on_corners, :2])


def test_virtual_lab_placement_poses_need_every_robot(tmp_path, capsys):
    path = tmp_path / "p.csv"
    path.write_text("uid,x_mm,y_mm\n1,0,0\n")
    try:
        status = main(
            ["virtual-lab", "--robots", "2", "--placement", "poses", "--poses", str(path)]
        )
    except SystemExit as exit:
        status = exit.code
    err = capsys.readouterr().err
    assert status == 2 and "give every robot's pose, uids 1..2" in err, err

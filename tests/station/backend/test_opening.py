"""The one opener: what a user names to reach a swarm is checked by one set of rules (each
refusal naming the option as typed, before any file is read), and every command that takes
the swarm options refuses the same mistake in the same words."""

from __future__ import annotations

import json

import pytest

from sim_backend.virtual_lab.lab import LiveLabConfig, VirtualLab
from sim_backend.world.config import WorldConfig
from station.backend import BackendError, SimWorld, open_backend, open_swarm, read_swarm
from station.backend.names import BACKEND_NAMES
from tests.station.cli_walk import run_cli
from vision_tracker.roster import Roster

MISSING = "no-such-file.json"  # a refusal comes before any file is read

REFUSED = [
    ("simm", {}, "unknown backend 'simm'; did you mean 'sim'?"),
    ("sim", {"port": "/dev/x"}, "--port cannot be used with the sim backend"),
    ("sim", {"lab": MISSING}, "--lab cannot be used with the sim backend"),
    (
        "sim",
        {"camera": "0", "calibration": MISSING},
        "--camera, --calibration cannot be used with the sim backend",
    ),
    ("virtual", {"camera": "0"}, "--camera cannot be used with the virtual backend"),
    ("virtual", {"port": "/dev/x", "lab": MISSING}, "--port cannot be used with the virtual"),
    (
        "virtual",
        {"lab": MISSING, "time_scale": 5.0},
        "--time-scale cannot be used with --lab (the lab file names the port, the camera and "
        "the clock)",
    ),
    ("real", {"lab": MISSING, "camera": "0"}, "--camera cannot be used with --lab"),
    ("real", {"roster": MISSING}, "the real backend needs --camera (or --lab)"),
    ("real", {"camera": "0"}, "the real backend needs --roster (or --lab)"),
    (
        "real",
        {"camera": "0", "roster_option": "--tags"},
        "the real backend needs --tags (or --lab)",
    ),
    (
        "virtual",
        {"tracked": True},
        "--tracked is for the sim backend; the virtual backend always tracks",
    ),
    ("real", {"profiles": MISSING}, "--profiles is for the sim backend, not the real backend"),
]


@pytest.mark.parametrize(("backend", "named", "message"), REFUSED)
def test_an_option_that_does_not_fit_the_backend_is_refused_by_the_name_typed(
    backend, named, message
):
    with pytest.raises(BackendError) as refused:
        read_swarm(backend, **named)
    assert str(refused.value).startswith(message)


def test_the_files_named_are_read_once_checked(tmp_path):
    roster = Roster.from_tags([3, 4], [1, 2]).save(tmp_path / "roster.toml")
    swarm = read_swarm("real", camera="0", roster=roster, time_scale=2.0)
    assert swarm.roster.uids.tolist() == [1, 2] and swarm.time_scale == 2.0
    broken = tmp_path / "lab.json"
    broken.write_text(json.dumps({"port": 3}))
    with pytest.raises(Exception, match="lab.json"):
        read_swarm("virtual", lab=broken)


def test_a_simulated_roster_needs_a_filmed_world():
    swarm = read_swarm("sim", roster=Roster.from_tags([1, 2]))
    with pytest.raises(BackendError, match="--roster cannot be used with the sim backend"):
        open_swarm(swarm, world=SimWorld(WorldConfig(robots=2)))
    filmed = SimWorld(WorldConfig(robots=2), uids=[1, 2], tags=[1, 2], tracked=True)
    with open_swarm(swarm, world=filmed, notify=lambda text: None) as backend:
        assert backend.uids == (1, 2)


def test_the_readme_s_open_backend_and_a_lab_started_with_the_user_s_clock_and_roster():
    with open_backend("virtual", lab_options={"robots": 2, "time_scale": 10}) as swarm:
        assert swarm.uids == (1, 2) and swarm.clock.scale == 10
    by_tag = Roster.from_tags([1, 2])  # as calibrate roster tracks robots: by tag alone
    swarm = read_swarm("virtual", roster=by_tag, time_scale=8.0)
    with open_swarm(swarm, lab_options={"robots": 2, "seed": 1}) as backend:
        assert backend.lab.clock.scale == 8.0 and backend.roster is by_tag


def test_the_real_backend_on_a_lab_file_takes_its_port_camera_clock_and_roster(tmp_path):
    with VirtualLab(LiveLabConfig(robots=2, time_scale=10.0, seed=2)) as lab:
        lab_file = lab.write_description(tmp_path / "lab.json")
        with open_swarm(read_swarm("real", lab=lab_file), notify=lambda text: None) as backend:
            assert backend.port == lab.port and backend.clock.scale == 10.0
            assert backend.uids == tuple(robot.uid for robot in lab.robots)


SPEC = 'program = "cpvm"\nduration_s = 5\n[robots]\ncount = 2\n'


def commands(tmp_path) -> dict[str, list[str]]:
    """Every command that takes --backend and the swarm options, ready for more options."""
    spec = tmp_path / "trial.toml"
    spec.write_text(SPEC)
    out = str(tmp_path / "out")
    return {
        "trial run": ["trial", "run", str(spec), "--out", out, "--backend"],
        "calibrate roster": ["calibrate", "roster", str(tmp_path / "lab"), "--backend"],
        "calibrate motors": ["calibrate", "motors", str(tmp_path / "lab"), "--backend"],
        "panel": ["panel", "--out", out, "--backend"],
    }


@pytest.mark.parametrize(
    ("more", "message"),
    [
        (["sim", "--port", "/dev/x"], "--port cannot be used with the sim backend"),
        (["virtual", "--lab", MISSING, "--time-scale", "2"], "--time-scale cannot be used"),
        (["virtual", "--camera", "0"], "--camera cannot be used with the virtual backend"),
        (["real"], "the real backend needs --camera (or --lab)"),
        (["rael"], "unknown backend 'rael'; did you mean 'real'?"),
    ],
)
def test_every_command_refuses_the_same_mistake_in_the_same_words(tmp_path, capsys, more, message):
    for name, argv in commands(tmp_path).items():
        if name == "calibrate motors":
            argv = [*argv[:3], "--roster", MISSING, *argv[3:]]
        status = run_cli([*argv, *more])
        err = capsys.readouterr().err
        assert status == 2 and err.count("\n") == 1 and message in err, (name, err)


def test_the_backend_option_lists_the_registered_names(capsys):
    assert run_cli(["trial", "run", "--help"]) == 0
    assert "--backend " + "|".join(BACKEND_NAMES) in capsys.readouterr().out

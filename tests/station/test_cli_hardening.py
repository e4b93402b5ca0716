"""What a user types wins over files, impossible values are refused by name, before any work."""

import json

import pandas as pd
import pytest

from station.apps.cli import build_parser
from station.apps.commands.pso_study import study_config_from
from station.apps.commands.sim import build_world_config
from tests.station.cli_walk import run_cli
from vision_tracker.arena import ArenaCalibration, ArenaLayout

PARSER = build_parser()


def one_line(capsys, status: int, *fragments: str) -> str:
    """The single stderr line of a refused command, holding every fragment."""
    captured = capsys.readouterr()
    assert status == 2, captured.err
    assert captured.err.count("\n") == 1 and "Traceback" not in captured.err, captured.err
    for fragment in fragments:
        assert fragment in captured.err, captured.err
    return captured.err


# -- options win over files (sim run: world TOML, kilombo.json; pso-study: study TOML) -------
WORLD_TOML = """robots = 7
seed = 5
[motion]
preset = "kilobot"
[light]
field = "rastrigin"
image_path = "from-file.png"
[comms]
distance_noise_mm = 3.0
msg_success = 0.5
"""
KILOMBO = {
    "nBots": 7,
    "randSeed": 5,
    "distanceNoise": 3,
    "msgSuccessRate": 0.5,
    "simulationTime": 5,
}
SIM_OPTIONS = [
    ("--robots", "9", lambda world, duration: world.robots, 9),
    ("--seed", "8", lambda world, duration: world.seed, 8),
    ("--preset", "thesis", lambda world, duration: world.motion.preset, "thesis"),
    ("--field", "parabolic", lambda world, duration: world.light.field, "parabolic"),
    ("--light-map", "typed.png", lambda world, duration: world.light.image_path, "typed.png"),
    ("--distance-noise", "1", lambda world, duration: world.comms.distance_noise_mm, 1.0),
    ("--msg-success", "0.9", lambda world, duration: world.comms.msg_success, 0.9),
    ("--duration", "0.5", lambda world, duration: duration, 0.5),
]
KILOMBO_KEYS = {"--robots", "--seed", "--distance-noise", "--msg-success", "--duration"}


SIM_CASES = [
    (source, *row)
    for source in ("--world", "--kilombo")
    for row in SIM_OPTIONS
    if source == "--world" or row[0] in KILOMBO_KEYS  # kilombo.json has no preset, field or map
]


@pytest.mark.parametrize(
    ("source", "option", "text", "read", "typed"),
    SIM_CASES,
    ids=[f"{case[0]} {case[1]} {case[2]}" for case in SIM_CASES],
)
def test_sim_run_options_win_over_the_world_file(tmp_path, source, option, text, read, typed):
    """`sim run --kilombo k.json --duration 0.5` used to run for the file's simulationTime."""
    path = tmp_path / ("world.toml" if source == "--world" else "kilombo.json")
    path.write_text(WORLD_TOML if source == "--world" else json.dumps(KILOMBO))
    base = ["sim", "run", "--out", "o", source, str(path)]
    from_file = read(*build_world_config(PARSER.parse_args(base)))
    assert from_file != typed  # the file sets something else (or leaves the default)
    assert read(*build_world_config(PARSER.parse_args([*base, option, text]))) == typed


def test_sim_run_runs_for_the_typed_duration_not_the_files(tmp_path, capsys):
    path = tmp_path / "kilombo.json"
    path.write_text(json.dumps({"nBots": 3, "simulationTime": 5}))
    out = tmp_path / "run"
    argv = ["sim", "run", "--out", str(out), "--kilombo", str(path), "--duration", "0.5"]
    assert run_cli([*argv, "--sample-every", "1"]) == 0
    assert pd.read_parquet(out / "trajectory.parquet")["tick"].max() == 16  # 0.5 s at 31/s


STUDY_TOML = """runs = 7
iterations = 8
particles = 9
seed = 3
setting = "standard"
memory = "cache"
schedule = "linear"
functions = ["rastrigin", "sphere"]
algorithms = ["npso"]
[noise]
rastrigin = [0.5]
sphere = [0.1]
"""
STUDY_OPTIONS = [
    ("--runs", "2", "runs", 2),
    ("--iterations", "3", "iterations", 3),
    ("--particles", "4", "particles", 4),
    ("--seed", "11", "seed", 11),
    ("--setting", "arena", "setting", "arena"),
    ("--memory", "reevaluate", "memory", "reevaluate"),
    ("--inertia", "constant", "schedule", "constant"),
    ("--functions", "sphere", "functions", ("sphere",)),
    ("--algorithms", "pso", "algorithms", ("pso",)),
    ("--noise", "0.25", "noise", {"rastrigin": (0.25,), "sphere": (0.25,)}),
]


@pytest.mark.parametrize(("option", "text", "field", "typed"), STUDY_OPTIONS)
def test_pso_study_options_win_over_the_study_file(tmp_path, option, text, field, typed):
    path = tmp_path / "study.toml"
    path.write_text(STUDY_TOML)
    base = ["pso-study", "--out", "o", "--config", str(path)]
    assert getattr(study_config_from(PARSER.parse_args(base)), field) != typed
    assert getattr(study_config_from(PARSER.parse_args([*base, option, text])), field) == typed


def test_quick_wins_over_the_file_and_options_over_quick(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text(STUDY_TOML)
    quick = study_config_from(
        PARSER.parse_args(["pso-study", "--out", "o", "--config", str(path), "--quick"])
    )
    assert (quick.runs, quick.particles, quick.seed) == (10, 20, 3)
    typed = ["pso-study", "--out", "o", "--config", str(path), "--quick", "--runs", "5"]
    assert study_config_from(PARSER.parse_args(typed)).runs == 5


# -- impossible values, refused by the option's name ---------------------------------------
@pytest.mark.parametrize("height", ["30", "34"])
def test_calibrate_arena_refuses_a_camera_at_or_below_the_tags(tmp_path, capsys, height):
    """30 mm against 34 mm tags used to give mirrored, shrunk poses and exit 0."""
    argv = [
        "calibrate",
        "arena",
        "--camera",
        str(tmp_path / "no-camera"),
        "--out",
        str(tmp_path / "a.json"),
    ]
    status = run_cli([*argv, "--camera-height-mm", height, "--tag-height-mm", "34"])
    one_line(
        capsys, status, "--camera-height-mm: the camera must be above the robots' tags (34 mm)"
    )
    assert not (tmp_path / "a.json").exists()


@pytest.mark.parametrize("height", ["0", "-5", "nan"])
def test_calibrate_arena_refuses_a_camera_height_that_is_not_positive(tmp_path, capsys, height):
    argv = ["calibrate", "arena", "--camera", "x", "--out", str(tmp_path / "a.json")]
    one_line(
        capsys, run_cli([*argv, f"--camera-height-mm={height}"]), "argument --camera-height-mm:"
    )


def write_calibration(path, **changes):
    """A valid calibration file (camera 1500 mm up, 34 mm tags), with ``changes``."""
    calibration = ArenaCalibration(
        image_size=(64, 48),
        homography=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
        layout=ArenaLayout(),
        reprojection_error_mm=0.0,
        reprojection_error_px=0.0,
        corner_tags_used=(583, 584, 585, 586),
        camera_centre_mm=(0.0, 0.0, 1500.0),
        tag_height_mm=34.0,
    )
    path.write_text(json.dumps({**json.loads(calibration.model_dump_json()), **changes}))
    path.with_name("roster.toml").write_text("[[robot]]\ntag = 1\nuid = 1\n")
    return [
        "track",
        "--camera",
        "x",
        "--calibration",
        str(path),
        "--roster",
        str(path.with_name("roster.toml")),
    ]


def test_track_refuses_a_calibration_whose_camera_is_below_the_tags(tmp_path, capsys):
    path = tmp_path / "arena.json"
    argv = write_calibration(path, camera_centre_mm=[0.0, 0.0, 30.0])
    status = run_cli([*argv, "--out", str(tmp_path / "out")])
    one_line(capsys, status, str(path), "must be above the robots' tags (tag_height_mm 34)")
    assert not (tmp_path / "out").exists()


def test_track_names_a_wrong_tag_family_by_its_option(tmp_path, capsys):
    argv = write_calibration(tmp_path / "arena.json")
    status = run_cli([*argv, "--out", str(tmp_path / "out"), "--family", "DICT_APRILTAG_36H11"])
    one_line(capsys, status, "--family: unknown tag family 'DICT_APRILTAG_36H11'; did you mean")


@pytest.mark.parametrize("fps", ["-1", "0", "nan", "inf"])
def test_track_refuses_a_frame_rate_that_is_not_positive(tmp_path, capsys, fps):
    """--fps -1 used to give negative times; --fps 0 silently became 30."""
    argv = ["track", "--camera", "x", "--calibration", "c", "--roster", "r", "--out", str(tmp_path)]
    one_line(capsys, run_cli([*argv, f"--fps={fps}"]), "argument --fps: must be a number > 0")


@pytest.mark.parametrize("duration", ["-1", "nan", "0", "inf"])
def test_sim_run_refuses_a_duration_that_is_not_positive(tmp_path, capsys, duration):
    """--duration -1 and nan used to raise from deep inside."""
    status = run_cli(["sim", "run", "--out", str(tmp_path / "o"), f"--duration={duration}"])
    one_line(capsys, status, "argument --duration: must be a number of seconds > 0")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("argv", "fragments"),
    [
        (
            ["ohc", "upload", "p.hex", "--time", "0"],
            ["argument --time: must be a number of seconds > 0"],
        ),
        (
            ["ohc", "upload", "p.hex", "--gap-ms", "-3"],
            ["argument --gap-ms: must be a number of milliseconds"],
        ),
        (["ohc", "debug", "--port", "p", "--time", "-1"], ["argument --time:"]),
        (
            ["swarm-study", "--out", "{tmp}", "--duration", "1"],
            ["--duration: must be at least 3.23 s"],
        ),
        (
            ["swarm-study", "--out", "{tmp}", "--seed", "-1"],
            ["argument --seed: must be an integer >= 0"],
        ),
        (["virtual-lab", "--wake-interval", "0"], ["argument --wake-interval:"]),
        (
            [
                "calibrate",
                "intrinsics",
                "--camera",
                "x",
                "--out",
                "{tmp}/l.json",
                "--marker-mm",
                "90",
            ],
            ["--marker-mm: a marker (90 mm) must be smaller than a square (80 mm)"],
        ),
        (
            [
                "calibrate",
                "intrinsics",
                "--camera",
                "x",
                "--out",
                "{tmp}/l.json",
                "--squares",
                "30x30",
            ],
            ["--dictionary: DICT_5X5_100 has 100 markers; a 30x30 board needs 450"],
        ),
    ],
)
def test_errors_name_the_option_typed_never_a_field(tmp_path, capsys, argv, fragments):
    argv = [arg.replace("{tmp}", str(tmp_path)) for arg in argv]
    err = one_line(capsys, run_cli(argv), *(f.replace("{tmp}", str(tmp_path)) for f in fragments))
    for field in ("duration_s", "packet_gap_s", "wake_interval_s", "marker_mm", "square_mm"):
        assert field not in err

"""Output paths are checked and made before any work: a bad --out costs nothing."""

import os

import cv2
import numpy as np
import pandas as pd
import pytest

from station.outputs import OutputError, prepare_output_dir, prepare_output_file
from tests.station.cli_walk import arguments, leaf_parsers, run_cli
from vision_tracker.arena import ArenaCalibration, ArenaLayout

# Every command that writes, with what else it needs to get as far as its outputs.
WRITERS = {
    ("demo",): [],
    ("pso-study",): ["--quick"],
    ("swarm-study",): ["--quick"],
    ("sweep",): ["{sweep}"],
    ("sim", "run"): ["--robots", "3", "--duration", "1"],
    ("track",): ["--camera", "{frames}", "--calibration", "{calibration}", "--roster", "{roster}"],
    ("calibrate", "arena"): ["--camera", "{frames}"],
    ("calibrate", "intrinsics"): ["--camera", "{frames}"],
    ("trial", "run"): ["{spec}", "--backend", "sim"],
    ("trial", "match"): ["{spec}", "--real", "virtual"],
    ("trial", "fit"): ["{spec}", "--real-from", "{kept}"],
    ("panel",): ["--backend", "sim"],
}
# Outputs with another name than --out (each one file), with what else the command needs.
OTHER_OUTPUTS = {(("virtual-lab",), "--describe"): ["--no-camera"]}
WRITES_A_FILE = {
    (("calibrate", "arena"), "--out"),
    (("calibrate", "intrinsics"), "--out"),
    *OTHER_OUTPUTS,
}
OUTPUTS = {**{(command, "--out"): extra for command, extra in WRITERS.items()}, **OTHER_OUTPUTS}


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    root = tmp_path_factory.mktemp("inputs")
    (root / "frames").mkdir()
    cv2.imwrite(str(root / "frames" / "0.png"), np.full((48, 64), 200, np.uint8))
    calibration = ArenaCalibration(
        image_size=(64, 48),
        homography=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
        layout=ArenaLayout(),
        reprojection_error_mm=0.0,
        reprojection_error_px=0.0,
        corner_tags_used=(583, 584, 585, 586),
    )
    calibration.save(root / "arena.json")
    (root / "roster.toml").write_text("[[robot]]\ntag = 1\nuid = 1\n")
    (root / "trial.toml").write_text('program = "pvm"\nduration_s = 2\n')
    (root / "sweep.toml").write_text("[grid]\nrobots = [3, 4]\n")
    (root / "kept").mkdir()
    pose = {"run": [0, 0], "t_s": [0.0, 1.0], "uid": [1, 1], "x_mm": [0.0, 0.0]}
    pd.DataFrame({**pose, "y_mm": [0.0, 0.0], "theta_rad": [0.0, 0.0]}).to_parquet(
        root / "kept" / "trajectory.parquet"
    )
    return {
        "kept": root / "kept",
        "spec": root / "trial.toml",
        "sweep": root / "sweep.toml",
        "frames": root / "frames",
        "calibration": root / "arena.json",
        "roster": root / "roster.toml",
    }


def test_every_command_with_an_output_is_in_the_table():
    writers = {
        command
        for command, parser in leaf_parsers()
        if any(action.dest == "out" for action in arguments(parser))
    }
    assert writers == set(WRITERS)


@pytest.mark.parametrize(
    ("command", "option"), list(OUTPUTS), ids=lambda v: " ".join(v) if isinstance(v, tuple) else v
)
def test_an_output_in_the_way_is_refused_before_any_work(command, option, inputs, tmp_path, capsys):
    """pso-study --out FILE used to run the whole study, then lose it on 'File exists'."""
    blocker = tmp_path / "taken"
    if (command, option) in WRITES_A_FILE:
        blocker.mkdir()  # a folder where the file should go
    else:
        blocker.write_text("an existing file")
    extra = [arg.format(**inputs) for arg in OUTPUTS[(command, option)]]
    status = run_cli([*command, option, str(blocker), *extra])
    captured = capsys.readouterr()
    assert status == 2, captured.err
    assert captured.err.count("\n") == 1, captured.err  # no progress bar: nothing ran
    assert f"error: {option} {blocker}" in captured.err
    assert captured.out == ""


def test_an_output_folder_is_made_and_an_existing_one_reused(tmp_path):
    made = prepare_output_dir(tmp_path / "a" / "b")
    assert made.is_dir()
    (made / "notes.txt").write_text("mine")
    assert prepare_output_dir(made) == made and (made / "notes.txt").read_text() == "mine"


def test_an_output_below_a_file_is_refused(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(
        OutputError, match=r"--out .*file/sub: cannot make the folder: Not a directory"
    ):
        prepare_output_dir(tmp_path / "file" / "sub")
    with pytest.raises(OutputError, match=r"--out .*file/c.json: .*file is a file, not a folder"):
        prepare_output_file(tmp_path / "file" / "c.json")
    path = prepare_output_file(tmp_path / "new" / "c.json", "--save")
    assert path.parent.is_dir() and not path.exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_a_folder_that_cannot_be_written_is_refused(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    with pytest.raises(OutputError, match="not writable"):
        prepare_output_dir(locked)

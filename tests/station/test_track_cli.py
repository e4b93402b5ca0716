"""`kilostation calibrate arena` and `kilostation track` end to end on rendered frames."""

import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from sim_backend.virtual_lab.camera import Imaging, RobotPoses, VirtualCamera
from station.apps.cli import main
from station.procedures.recording import read_entities, recording_ids
from station.procedures.trials.trajectory import (
    TrajectoryWriter,
    read_trajectory,
    table_state_names,
)
from tests.vision_tracker.scenes import empty_state, grid_state
from vision_tracker.tracker import STATE_NAMES, PoseBatch

ROBOTS = 6


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """A folder of rendered frames of 6 moving robots (plus one stray tag), a roster, an empty frame."""
    root = tmp_path_factory.mktemp("lab")
    camera = VirtualCamera(imaging=Imaging(noise_sigma=3), seed=1)
    start = grid_state(ROBOTS, seed=3)
    frames = root / "frames"
    frames.mkdir()
    for k in range(8):
        x = np.r_[start.x_mm + 3.0 * k, 0.0]
        y = np.r_[start.y_mm, 0.0]
        state = RobotPoses(x, y, np.r_[start.theta_rad, 0.0], np.r_[start.tag_ids, 321])
        cv2.imwrite(str(frames / f"{k:03d}.png"), camera.render(state, k))
    cv2.imwrite(str(root / "empty.png"), camera.render(empty_state()))
    roster = root / "roster.toml"
    roster.write_text("".join(f"[[robot]]\ntag = {t}\nuid = {10 + t}\n" for t in range(ROBOTS)))
    return root


def calibrate(lab, out):
    return main(
        [
            "calibrate",
            "arena",
            "--camera",
            str(lab / "empty.png"),
            "--out",
            str(out),
            "--camera-height-mm",
            "1500",
            "--tag-height-mm",
            "34",
        ]
    )


def test_calibrate_then_track_writes_the_table_and_the_recording(lab, tmp_path, capsys):
    calibration = tmp_path / "arena.json"
    assert calibrate(lab, calibration) == 0
    assert "reprojection error" in capsys.readouterr().err
    out = tmp_path / "run"
    status = main(
        [
            "track",
            "--camera",
            str(lab / "frames"),
            "--calibration",
            str(calibration),
            "--roster",
            str(lab / "roster.toml"),
            "--out",
            str(out),
            "--fps",
            "10",
            "--run",
            "2",
        ]
    )
    err = capsys.readouterr().err
    assert status == 0
    assert err.count("tag 321 is not in the roster") == 1
    table = pd.read_parquet(out / "trajectory.parquet")
    assert list(table.columns) == [
        "run",
        "t_s",
        "tick",
        "uid",
        "x_mm",
        "y_mm",
        "theta_rad",
        "state",
    ]
    assert len(table) == 8 * ROBOTS and set(table.uid) == set(range(10, 10 + ROBOTS))
    assert (table.run == 2).all() and np.allclose(sorted(set(table.t_s)), np.arange(8) / 10)
    start = grid_state(ROBOTS, seed=3)
    last = table[table.t_s == table.t_s.max()].sort_values("uid")
    assert np.abs(last.x_mm.to_numpy() - (start.x_mm + 21.0)).max() < 1.0
    entities = read_entities(out / "tracking.rrd")
    assert {"/camera/image", "/camera/detections", "/arena/robots", "/arena/trails"} <= set(
        entities
    )
    robots = entities["/arena/robots"]
    assert robots.num_rows == 8
    drawn = np.array(robots.column("Points2D:positions").to_pylist()[-1])
    labels = [int(u) for u in robots.column("Points2D:labels").to_pylist()[-1]]
    assert len(drawn) == ROBOTS
    # Drawn like the camera and like sim trials: x right, y down (arena y negated).
    by_uid = last.set_index("uid").loc[labels]
    assert np.allclose(drawn, np.column_stack([by_uid.x_mm, -by_uid.y_mm]), atol=1e-3)
    assert recording_ids(out / "tracking.rrd") == [("kilostation", "track-2")]


def test_track_stops_after_max_frames(lab, tmp_path):
    calibration = tmp_path / "arena.json"
    calibrate(lab, calibration)
    out = tmp_path / "short"
    args = [
        "track",
        "--camera",
        str(lab / "frames"),
        "--calibration",
        str(calibration),
        "--roster",
        str(lab / "roster.toml"),
        "--out",
        str(out),
        "--max-frames",
        "3",
        "--image-every",
        "0",
    ]
    assert main(args) == 0
    assert pd.read_parquet(out / "trajectory.parquet").t_s.nunique() == 3
    assert "/camera/image" not in read_entities(out / "tracking.rrd")


def test_a_camera_that_cannot_be_opened_is_one_line_and_exit_2(lab, tmp_path, capsys):
    calibration = tmp_path / "arena.json"
    calibrate(lab, calibration)
    capsys.readouterr()
    status = main(
        [
            "track",
            "--camera",
            "63",
            "--calibration",
            str(calibration),
            "--roster",
            str(lab / "roster.toml"),
            "--out",
            str(tmp_path / "x"),
        ]
    )
    err = capsys.readouterr().err
    assert status == 2
    assert err == "kilostation track: error: cannot open camera 63\n"


def test_bad_calibration_and_roster_files_are_one_line(lab, tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    status = main(
        [
            "track",
            "--camera",
            str(lab / "frames"),
            "--calibration",
            str(bad),
            "--roster",
            str(lab / "roster.toml"),
            "--out",
            str(tmp_path / "x"),
        ]
    )
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "bad.json" in err and "Field required" in err
    roster = tmp_path / "roster.toml"
    roster.write_text("[[robot]]\ntag = 1\nuid = 1\n[[robot]]\ntag = 1\nuid = 2\n")
    calibrate(lab, tmp_path / "arena.json")
    capsys.readouterr()
    status = main(
        [
            "track",
            "--camera",
            str(lab / "frames"),
            "--calibration",
            str(tmp_path / "arena.json"),
            "--roster",
            str(roster),
            "--out",
            str(tmp_path / "x"),
        ]
    )
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "both have tag 1" in err


def test_calibrating_a_frame_without_corner_tags_fails_clearly(lab, tmp_path, capsys):
    frame = cv2.imread(str(lab / "empty.png"), cv2.IMREAD_GRAYSCALE)
    frame[:, :] = 200
    cv2.imwrite(str(tmp_path / "blank.png"), frame)
    status = main(
        [
            "calibrate",
            "arena",
            "--camera",
            str(tmp_path / "blank.png"),
            "--out",
            str(tmp_path / "a.json"),
        ]
    )
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith(
        "kilostation calibrate arena: error: only 0 of the corner tags are visible"
    )
    assert not (tmp_path / "a.json").exists()


def test_the_installed_console_script_calibrates(lab, tmp_path):
    beside = Path(sys.executable).with_name("kilostation")
    script = str(beside) if beside.is_file() else shutil.which("kilostation")
    assert script, "the kilostation console script is not installed"
    out = tmp_path / "arena.json"
    done = subprocess.run(
        [script, "calibrate", "arena", "--camera", str(lab / "empty.png"), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert "corner tags [583, 584, 585, 586]" in done.stderr
    assert out.is_file()


def test_ctrl_c_keeps_what_was_tracked(lab, tmp_path):
    """SIGINT mid-run: exit 130, and the table and recording hold the frames done so far."""
    import os
    import signal

    calibration = tmp_path / "arena.json"
    calibrate(lab, calibration)
    frames = sorted((lab / "frames").iterdir())
    long_run = tmp_path / "long"
    long_run.mkdir()
    for k in range(400):
        os.symlink(frames[k % len(frames)], long_run / f"{k:04d}.png")
    out = tmp_path / "interrupted"
    script = Path(sys.executable).with_name("kilostation")
    process = subprocess.Popen(
        [
            str(script),
            "track",
            "--camera",
            str(long_run),
            "--calibration",
            str(calibration),
            "--roster",
            str(lab / "roster.toml"),
            "--out",
            str(out),
            "--fps",
            "2",
        ],
        stderr=subprocess.PIPE,
    )
    seen = b""
    while b": 3frame [" not in seen:  # the progress bar has counted three frames
        chunk = process.stderr.read1(256)
        assert chunk, seen.decode()
        seen += chunk
    process.send_signal(signal.SIGINT)
    _, rest = process.communicate(timeout=60)
    err = (seen + rest).decode()
    assert process.returncode == 130, err
    assert "interrupt: keeping the frames tracked so far" in err, err
    assert "kilostation track: interrupted; kept the frames tracked so far" in err, err
    table = pd.read_parquet(out / "trajectory.parquet")
    assert 3 <= table.t_s.nunique() < 400, err
    logged = read_entities(out / "tracking.rrd")["/arena/robots"].num_rows
    # the first Ctrl-C ends tracking between frames: every frame is in both files
    assert logged == table.t_s.nunique(), (logged, table.t_s.nunique(), err)


def test_an_unreadable_frame_mid_run_keeps_the_frames_before(lab, tmp_path, capsys):
    calibration = tmp_path / "arena.json"
    calibrate(lab, calibration)
    folder = tmp_path / "frames"
    folder.mkdir()
    for k, frame in enumerate(sorted((lab / "frames").iterdir())[:3]):
        shutil.copy(frame, folder / f"{k:03d}.png")
    (folder / "003.png").write_bytes(b"not a png")
    capsys.readouterr()
    out = tmp_path / "partial"
    status = main(
        [
            "track",
            "--camera",
            str(folder),
            "--calibration",
            str(calibration),
            "--roster",
            str(lab / "roster.toml"),
            "--out",
            str(out),
        ]
    )
    err = capsys.readouterr().err
    assert status == 2
    assert (
        err.strip().splitlines()[-1]
        == f"kilostation track: error: cannot read image {folder / '003.png'}"
    )
    assert pd.read_parquet(out / "trajectory.parquet").t_s.nunique() == 3
    assert read_entities(out / "tracking.rrd")["/arena/robots"].num_rows == 3


def test_another_tag_family_end_to_end(tmp_path, capsys):
    """AprilTag 25h9 robots (ids 0-2) and corner tags 31-34 given by a layout file."""
    from sim_backend.virtual_lab.camera import ArenaScene

    scene = ArenaScene(family="DICT_APRILTAG_25h9", corner_tag_ids=(31, 32, 33, 34))
    camera = VirtualCamera(scene=scene, seed=2)
    (tmp_path / "empty.png").write_bytes(cv2.imencode(".png", camera.render(empty_state()))[1])
    frames = tmp_path / "frames"
    frames.mkdir()
    state = grid_state(3, seed=1)
    for k in range(2):
        cv2.imwrite(str(frames / f"{k}.png"), camera.render(state, k))
    corners = "\n".join(f"{i} = [{x}, {y}]" for i, (x, y) in scene.corner_tag_positions().items())
    (tmp_path / "layout.toml").write_text(f"corner_tag_size_mm = 60\n[corner_tags]\n{corners}\n")
    (tmp_path / "roster.toml").write_text(
        "".join(f"[[robot]]\ntag = {t}\nuid = {t}\n" for t in range(3))
    )
    family = ["--family", "DICT_APRILTAG_25h9"]
    assert (
        main(
            [
                "calibrate",
                "arena",
                "--camera",
                str(tmp_path / "empty.png"),
                "--out",
                str(tmp_path / "a.json"),
                "--layout",
                str(tmp_path / "layout.toml"),
                "--camera-height-mm",
                "1500",
                "--tag-height-mm",
                "34",
                *family,
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "track",
                "--camera",
                str(frames),
                "--calibration",
                str(tmp_path / "a.json"),
                "--roster",
                str(tmp_path / "roster.toml"),
                "--out",
                str(tmp_path / "run"),
                *family,
            ]
        )
        == 0
    )
    table = pd.read_parquet(tmp_path / "run" / "trajectory.parquet").sort_values(["t_s", "uid"])
    assert len(table) == 6
    assert np.abs(table.x_mm.to_numpy()[:3] - state.x_mm).max() < 1.0
    status = main(
        [
            "track",
            "--camera",
            str(frames),
            "--calibration",
            str(tmp_path / "a.json"),
            "--roster",
            str(tmp_path / "roster.toml"),
            "--out",
            str(tmp_path / "x"),
            "--family",
            "DICT_APRILTAG_25H9",
        ]
    )
    assert status == 2 and "did you mean 'DICT_APRILTAG_25h9'" in capsys.readouterr().err


def test_track_writes_the_state_column_as_a_trial_writes_it(lab, tmp_path):
    calibration = tmp_path / "arena.json"
    assert calibrate(lab, calibration) == 0
    argv = ["track", "--camera", str(lab / "frames"), "--calibration", str(calibration)]
    argv += ["--roster", str(lab / "roster.toml"), "--out", str(tmp_path / "run"), "--fps", "10"]
    assert main([*argv, "--image-every", "0"]) == 0
    tracked = pq.read_table(tmp_path / "run" / "trajectory.parquet")
    # a trial on a camera's swarm writes the tracker's states through the trial's writer
    writer = TrajectoryWriter(tmp_path / "trial" / "trajectory.parquet")
    uids = np.arange(ROBOTS)
    seen = np.full(ROBOTS, STATE_NAMES.index("seen"), np.int8)
    writer.add(0.0, PoseBatch(0.0, 0, uids, uids * 1.0, uids * 1.0, uids * 0.0, seen))
    writer.close()
    trial = read_trajectory(tmp_path / "trial")
    assert tracked.schema.field("state").type == trial.schema.field("state").type == pa.int8()
    assert table_state_names(tracked) == table_state_names(trial) == STATE_NAMES
    assert set(tracked.column("state").to_pylist()) == {STATE_NAMES.index("seen")}

"""`--detector` reaches every command that finds tags, and changes what it finds."""

import cv2
import numpy as np
import pandas as pd
import pytest

from sim_backend.programs import load_registry
from sim_backend.virtual_lab.camera import VirtualCamera
from sim_backend.virtual_lab.hard_frames import hard_frames
from sim_backend.world.config import WorldConfig
from station.apps import options
from station.backend import BackendError
from station.backend.real import RealBackend
from station.backend.sim import SimBackend
from tests.station.cli_walk import leaf_parsers, run_cli
from tests.station.test_trial_run import write_spec
from tests.vision_tracker.scenes import empty_state
from vision_tracker.roster import Roster
from vision_tracker.tag_detector import DETECTORS
from vision_tracker.tracker import STATE_NAMES


def test_every_command_that_finds_tags_takes_the_detector_option():
    finders, takers = [], []
    for path, parser in leaf_parsers():
        flags = {flag: action for action in parser._actions for flag in action.option_strings}
        if "--family" in flags:
            finders.append(path)
            assert flags["--detector"].choices == DETECTORS, path
            assert flags["--detector"].default == "auto", path
        if "--detector" in flags:
            takers.append(path)
    assert {("track",), ("calibrate", "arena")} <= set(finders)
    # trial run, trial match and the panel: their backends track
    assert set(finders) | {("trial", "run"), ("trial", "match"), ("panel",)} == set(takers)
    assert options.DETECTORS == DETECTORS


@pytest.fixture(scope="module")
def small_tags(tmp_path_factory):
    """Three frames of 30 still robots with 12 to 25 px tags, the empty arena, a roster."""
    root = tmp_path_factory.mktemp("small")
    frame = hard_frames("small_tags", frames=1, seed=1)[0]
    (root / "frames").mkdir()
    for k in range(3):
        cv2.imwrite(str(root / "frames" / f"{k:03d}.png"), frame.image)
    cv2.imwrite(str(root / "empty.png"), VirtualCamera().render(empty_state()))
    tags = frame.ids[frame.robot].tolist()
    (root / "roster.toml").write_text("".join(f"[[robot]]\ntag = {t}\nuid = {t}\n" for t in tags))
    return root, len(tags)


def calibrate(root, out, *extra) -> int:
    argv = ["calibrate", "arena", "--camera", str(root / "empty.png"), "--out", str(out)]
    return run_cli(argv + ["--camera-height-mm", "1500", "--tag-height-mm", "34", *extra])


def track(root, calibration, out, *extra) -> int:
    argv = ["track", "--camera", str(root / "frames"), "--calibration", str(calibration)]
    argv += ["--roster", str(root / "roster.toml"), "--out", str(out), "--fps", "30"]
    return run_cli(argv + ["--image-every", "0", *extra])


def test_track_follows_the_detector_it_is_given(small_tags, tmp_path):
    root, robots = small_tags
    assert calibrate(root, tmp_path / "arena.json") == 0
    seen = {}
    for kind in DETECTORS:
        assert track(root, tmp_path / "arena.json", tmp_path / kind, "--detector", kind) == 0
        table = pd.read_parquet(tmp_path / kind / "trajectory.parquet")
        seen[kind] = set(table.uid[table.state == STATE_NAMES.index("seen")])
    assert len(seen["apriltag3"]) == robots
    assert seen["auto"] == seen["apriltag3"]
    assert seen["aruco"] < seen["apriltag3"]


@pytest.mark.parametrize("kind", DETECTORS)
def test_calibrate_arena_reads_the_corner_tags_with_each_detector(small_tags, tmp_path, kind):
    root, _ = small_tags
    assert calibrate(root, tmp_path / "arena.json", "--detector", kind) == 0


@pytest.mark.parametrize("command", ["track", "calibrate"])
def test_a_family_the_detector_lacks_is_one_line_naming_the_option(
    small_tags, tmp_path, capsys, command
):
    root, _ = small_tags
    calibrate(root, tmp_path / "arena.json")
    capsys.readouterr()
    extra = ["--family", "DICT_APRILTAG_36h10", "--detector", "apriltag3"]
    if command == "track":
        status = track(root, tmp_path / "arena.json", tmp_path / "out", *extra)
    else:
        status = calibrate(root, tmp_path / "new.json", *extra)
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1
    assert "--family: AprilTag 3 (detector apriltag3 or auto) has no 36h10 family" in err
    assert not (tmp_path / "out").exists() and not (tmp_path / "new.json").exists()


def test_the_tracked_sim_backend_tracks_with_the_detector_it_is_given():
    with SimBackend(WorldConfig(robots=4, seed=5), tracked=True, detector="apriltag3") as backend:
        backend.upload(load_registry().get("cpvm").program)
        batch = list(backend.observe(0.5))[-1]
        x, y, _ = backend.live.poses()
        order = np.argsort(batch.uid)
        assert batch.tracked and sorted(batch.uid.tolist()) == [1, 2, 3, 4]
        assert np.hypot(batch.x_mm[order] - x, batch.y_mm[order] - y).max() < 3.0
    with pytest.raises(BackendError, match="unknown detector 'apriltag'; did you mean"):
        SimBackend(WorldConfig(robots=2), tracked=True, detector="apriltag")


def test_the_real_backend_builds_its_tracker_with_the_detector_it_is_given():
    roster = Roster.from_tags([1, 2])
    with pytest.raises(BackendError, match="family: AprilTag 3 .* has no 36h10 family"):
        RealBackend(
            "loop://", "0", roster=roster, family="DICT_APRILTAG_36h10", detector="apriltag3"
        )
    with pytest.raises(BackendError, match="detector: Input should be"):
        RealBackend("loop://", "0", roster=roster, detector="fast")


def test_trial_run_passes_the_detector_to_its_backend(tmp_path, capsys):
    spec = str(write_spec(tmp_path, 2.0))
    base = ["trial", "run", spec, "--backend", "sim", "--tracked", "--out"]
    assert run_cli([*base, str(tmp_path / "a"), "--detector", "apriltag3"]) == 0
    trajectory = pd.read_parquet(tmp_path / "a" / "trajectory.parquet")
    assert (trajectory["track"] == 1).mean() > 0.9
    capsys.readouterr()
    assert run_cli([*base, str(tmp_path / "b"), "--detector", "fast"]) == 2
    assert "argument --detector: invalid choice: 'fast'" in capsys.readouterr().err

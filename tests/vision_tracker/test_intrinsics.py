"""Intrinsics from rendered views of a ChArUco board recover the virtual camera's lens."""

import cv2
import numpy as np
import pytest
from pydantic import ValidationError

from sim_backend.virtual_lab.camera import CameraModel, Imaging, VirtualCamera, board_corners
from station.apps.cli import main
from vision_tracker.arena import Intrinsics, load_intrinsics
from vision_tracker.errors import ArenaCalibrationError
from vision_tracker.intrinsics import CharucoBoardSpec, calibrate_intrinsics

SPEC = CharucoBoardSpec()
POSES = [
    ((0, 0, 300), (0, 0, 0)),
    ((-250, -150, 200), (20, -15, 5)),
    ((250, 150, 250), (-20, 15, -5)),
    ((250, -150, 150), (15, 20, 10)),
    ((-250, 150, 350), (-15, -20, -10)),
    ((0, 0, 500), (25, 0, 30)),
    ((-300, 0, 250), (0, 25, -20)),
    ((300, 0, 250), (-25, -10, 15)),
]


@pytest.fixture(scope="module")
def lens():
    camera = VirtualCamera(
        CameraModel(width_px=960, height_px=540, dist_coeffs=(-0.12, 0.03, 0, 0, 0)),
        imaging=Imaging(noise_sigma=2),
        seed=0,
    )
    margin = int(SPEC.square_mm / 2 * 60 / SPEC.square_mm)
    texture = cv2.copyMakeBorder(SPEC.image(60), *(margin,) * 4, cv2.BORDER_CONSTANT, value=255)
    width = (SPEC.squares_x + 1) * SPEC.square_mm
    height = (SPEC.squares_y + 1) * SPEC.square_mm
    views = [
        camera.render_board(texture, board_corners(width, height, c, a), k)
        for k, (c, a) in enumerate(POSES)
    ]
    return camera, views


def undistorted(points, k, d):
    return cv2.undistortPoints(points.reshape(-1, 1, 2), k, d, P=k).reshape(-1, 2)


def test_the_fitted_lens_undoes_the_true_distortion(lens):
    camera, views = lens
    intrinsics = calibrate_intrinsics(views, SPEC)
    assert intrinsics.rms_px < 0.5
    assert intrinsics.image_size == (960, 540)
    grid = np.stack(np.meshgrid(np.linspace(20, 940, 12), np.linspace(20, 520, 8)), -1).reshape(
        -1, 2
    )
    truth = undistorted(grid, camera.camera_matrix, camera.dist_coeffs)
    fitted = undistorted(grid, intrinsics.k, intrinsics.d)
    # the same ideal image up to the focal-length scale the views cannot fully fix
    scale = (
        np.linalg.norm(fitted - fitted.mean(0), axis=1).sum()
        / np.linalg.norm(truth - truth.mean(0), axis=1).sum()
    )
    assert abs(scale - 1) < 0.03
    assert np.abs((fitted - fitted.mean(0)) / scale - (truth - truth.mean(0))).max() < 1.5


def test_too_few_board_views_is_a_clear_error(lens):
    _, views = lens
    blank = np.full_like(views[0], 200)
    with pytest.raises(
        ArenaCalibrationError, match=r"found in 2 views \(1 without enough corners\); at least 3"
    ):
        calibrate_intrinsics([views[0], views[1], blank], SPEC)


def test_board_spec_is_checked():
    with pytest.raises(ValidationError, match="must be smaller than a square"):
        CharucoBoardSpec(square_mm=40, marker_mm=45)
    with pytest.raises(ValidationError, match="unknown marker dictionary"):
        CharucoBoardSpec(dictionary="DICT_9X9_1")
    with pytest.raises(ValidationError, match="DICT_5X5_100 has 100 markers; a 30x30 board needs"):
        CharucoBoardSpec(squares_x=30, squares_y=30)


def test_calibrate_intrinsics_command_writes_a_file_arena_accepts(lens, tmp_path, capsys):
    _, views = lens
    folder = tmp_path / "views"
    folder.mkdir()
    for k, view in enumerate(views):
        cv2.imwrite(str(folder / f"{k:02d}.png"), view)
    out = tmp_path / "lens.json"
    assert main(["calibrate", "intrinsics", "--camera", str(folder), "--out", str(out)]) == 0
    assert "rms" in capsys.readouterr().err
    assert isinstance(load_intrinsics(out), Intrinsics)
    with pytest.raises(SystemExit, match="2"):
        main(
            [
                "calibrate",
                "intrinsics",
                "--camera",
                str(folder),
                "--out",
                str(out),
                "--squares",
                "7by5",
            ]
        )
    assert "argument --squares: must look like 7x5" in capsys.readouterr().err


def test_tracking_through_a_fitted_lens_meets_the_degraded_bound():
    """Board views -> intrinsics -> arena calibration -> poses within 2 mm and 4 degrees."""
    from tests.vision_tracker.scenes import (
        DEGRADED,
        TAG_HEIGHT_MM,
        empty_state,
        grid_state,
        pose_errors,
        rms,
    )
    from vision_tracker.arena import calibrate_arena
    from vision_tracker.pipeline import TrackingPipeline
    from vision_tracker.roster import Roster
    from vision_tracker.tag_detector import DetectorConfig, TagDetector

    camera = VirtualCamera(
        CameraModel(dist_coeffs=(-0.12, 0.03, 0, 0, 0)), imaging=DEGRADED, seed=8
    )
    texture = cv2.copyMakeBorder(SPEC.image(60), *(30,) * 4, cv2.BORDER_CONSTANT, value=255)
    size = ((SPEC.squares_x + 1) * SPEC.square_mm, (SPEC.squares_y + 1) * SPEC.square_mm)
    views = [
        camera.render_board(texture, board_corners(*size, c, a), k)
        for k, (c, a) in enumerate(POSES)
    ]
    intrinsics = calibrate_intrinsics(views, SPEC)
    corners = TagDetector(DetectorConfig(corner_refinement="subpix")).detect(
        camera.render(empty_state())
    )
    calibration = calibrate_arena(
        corners, (1920, 1080), intrinsics=intrinsics, tag_height_mm=TAG_HEIGHT_MM
    )
    state = grid_state(30, seed=12)
    result = TrackingPipeline(calibration, Roster.from_tags(list(range(30)))).process_image(
        camera.render(state, 99), 0.0
    )
    error_mm, error_rad = pose_errors(result.poses, state)
    assert len(error_mm) >= 27
    assert rms(error_mm) <= 2.0 and np.degrees(rms(error_rad)) <= 4.0


def test_ctrl_c_fits_the_views_taken_so_far(lens, tmp_path):
    """A first SIGINT ends the views after the one in hand: the lens is fitted from those
    taken and written, and the command says so and exits 130."""
    import os
    import re
    import signal
    import subprocess
    import sys

    _, views = lens
    frames = tmp_path / "frames"
    frames.mkdir()
    for k, view in enumerate(views):
        cv2.imwrite(str(frames / f"{k:02d}.png"), view)
    long_run = tmp_path / "long"
    long_run.mkdir()
    for k in range(400):
        os.symlink(frames / f"{k % len(views):02d}.png", long_run / f"{k:04d}.png")
    out = tmp_path / "lens.json"
    command = [sys.executable, "-m", "station.apps.cli", "calibrate", "intrinsics"]
    process = subprocess.Popen(
        [*command, "--camera", str(long_run), "--out", str(out)],
        stderr=subprocess.PIPE,
    )
    seen = b""
    while not [n for n in re.findall(rb": (\d+)view \[", seen) if int(n) >= 4]:  # 4 views in
        chunk = process.stderr.read1(256)
        assert chunk, seen.decode()
        seen += chunk
    process.send_signal(signal.SIGINT)
    _, rest = process.communicate(timeout=60)
    err = (seen + rest).decode()
    assert process.returncode == 130, err
    assert "interrupt: fitting the board views taken so far" in err, err
    taken = int(err.split("interrupted; fitted from the ")[1].split(" views taken")[0])
    assert 4 <= taken < 400, err
    assert isinstance(load_intrinsics(out), Intrinsics), err

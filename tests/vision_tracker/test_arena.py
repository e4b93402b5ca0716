"""Arena calibration from corner tags: fit quality, camera centre, files, and clear failures."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_backend.virtual_lab.camera import CameraModel, VirtualCamera, WorldState
from tests.vision_tracker.scenes import TAG_HEIGHT_MM, calibrated, empty_state
from vision_tracker.arena import (
    ArenaCalibration,
    ArenaLayout,
    Intrinsics,
    calibrate_arena,
    load_layout,
)
from vision_tracker.detection import DetectorConfig, TagDetector
from vision_tracker.errors import ArenaCalibrationError
from vision_tracker.pipeline import TrackingPipeline
from vision_tracker.roster import Roster


@pytest.fixture(scope="module")
def camera():
    return VirtualCamera(CameraModel(tilt_deg=3, yaw_deg=-2, fit_margin=1.08), seed=0)


@pytest.fixture(scope="module")
def calibration(camera):
    return calibrated(camera)


def test_fit_is_tight_and_the_camera_is_found(camera, calibration):
    assert calibration.reprojection_error_mm < 0.5
    assert calibration.reprojection_error_px < 0.5
    assert calibration.corner_tags_used == (583, 584, 585, 586)
    assert np.allclose(calibration.camera_centre_mm, camera.centre_mm, atol=15.0)


def test_intrinsics_give_the_camera_centre_directly():
    camera = VirtualCamera(CameraModel(dist_coeffs=(-0.1, 0.02, 0, 0, 0)), seed=0)
    calibration = calibrated(camera, use_intrinsics=True)
    assert np.allclose(calibration.camera_centre_mm, camera.centre_mm, atol=5.0)
    assert calibration.reprojection_error_mm < 0.5


@settings(max_examples=40, deadline=None)
@given(st.floats(-550, 550), st.floats(-440, 440), st.sampled_from([0.0, TAG_HEIGHT_MM]))
def test_pixels_and_millimetres_invert_each_other(calibration, x, y, height):
    point = np.array([[x, y]])
    pixel = calibration.to_pixels(point, height)
    assert np.allclose(calibration.to_arena(pixel, height), point, atol=1e-6)


def test_pixels_of_a_point_match_the_camera_projection(camera, calibration):
    point = np.array([[200.0, -150.0, TAG_HEIGHT_MM]])
    assert np.allclose(calibration.to_pixels(point[:, :2]), camera.project(point), atol=0.5)


def test_file_round_trip(tmp_path, calibration):
    path = calibration.save(tmp_path / "arena.json")
    assert ArenaCalibration.load(path) == calibration


def test_bad_files_name_the_file_and_the_key(tmp_path, calibration):
    broken = tmp_path / "broken.json"
    broken.write_text('{"version": 1,\n  "image_size": [1, 2]\n  oops')
    with pytest.raises(ArenaCalibrationError, match=r"broken.json line 3: not JSON"):
        ArenaCalibration.load(broken)
    data = json.loads(calibration.model_dump_json())
    del data["homography"]
    data["zoom"] = 2
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps(data))
    with pytest.raises(ArenaCalibrationError, match=r"wrong.json: homography: Field required"):
        ArenaCalibration.load(wrong)
    with pytest.raises(ArenaCalibrationError, match=r"cannot read calibration file .*absent.json"):
        ArenaCalibration.load(tmp_path / "absent.json")


def test_a_corner_tag_hidden_by_a_robot_is_named(camera):
    on_tag = WorldState(np.array([-506.5]), np.array([-394.5]), np.zeros(1), np.array([1]))
    found = TagDetector().detect(camera.render(on_tag))
    assert 583 not in found.ids.tolist()
    with pytest.raises(
        ArenaCalibrationError, match=r"only 3 of the corner tags .*missing ids \[583\]"
    ):
        calibrate_arena(found, (1920, 1080))


def test_too_few_corner_tags_and_parallax_without_a_camera():
    camera = VirtualCamera(seed=0)
    found = TagDetector(DetectorConfig(corner_refinement="subpix")).detect(
        camera.render(empty_state())
    )
    five = ArenaLayout(corner_tags={**ArenaLayout().corner_tags, 1: (0.0, 0.0)})
    assert calibrate_arena(found, (1920, 1080), layout=five).corner_tags_used == (
        583,
        584,
        585,
        586,
    )
    keep = found.ids != 586
    fewer = type(found)(found.ids[keep], found.corners[keep])
    with pytest.raises(
        ArenaCalibrationError, match=r"only 3 of the corner tags .* missing ids \[586\]"
    ):
        calibrate_arena(fewer, (1920, 1080))
    with pytest.raises(ArenaCalibrationError, match="needs --camera-height-mm or intrinsics"):
        calibrate_arena(found, (1920, 1080), tag_height_mm=30)
    wrong_size = Intrinsics(camera_matrix=camera.camera_matrix.tolist(), image_size=(640, 480))
    with pytest.raises(ArenaCalibrationError, match="intrinsics are for 640x480 images"):
        calibrate_arena(found, (1920, 1080), intrinsics=wrong_size)


def test_layout_file(tmp_path):
    path = tmp_path / "layout.toml"
    path.write_text(
        "corner_tag_size_mm = 50\n[corner_tags]\n10 = [-500, -400]\n11 = [500, -400]\n12 = [500, 400]\n13 = [-500, 400]\n"
    )
    layout = load_layout(path)
    assert layout.corner_tags[12] == (500.0, 400.0) and layout.corner_tag_size_mm == 50
    path.write_text("[corner_tags]\n10 = [0, 0]\n")
    with pytest.raises(ArenaCalibrationError, match="layout.toml: .*at least 4 corner tags"):
        load_layout(path)


def test_a_frame_of_another_size_than_the_calibration_is_refused(calibration):
    pipeline = TrackingPipeline(calibration, Roster.from_tags([1]))
    with pytest.raises(
        ArenaCalibrationError,
        match="frame 0 is 1280x720 px but the arena calibration is for 1920x1080",
    ):
        pipeline.process_image(np.zeros((720, 1280), np.uint8), 0.0)

"""Arena calibration from corner tags: fit quality, camera centre, files, and clear failures."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_backend.virtual_lab.camera import CameraModel, RobotPoses, VirtualCamera
from tests.vision_tracker.scenes import TAG_HEIGHT_MM, calibrated, empty_state
from vision_tracker.arena import (
    ArenaCalibration,
    ArenaLayout,
    Intrinsics,
    calibrate_arena,
    load_layout,
)
from vision_tracker.errors import ArenaCalibrationError
from vision_tracker.pipeline import TrackingPipeline
from vision_tracker.roster import Roster
from vision_tracker.tag_detector import DetectorConfig, TagDetector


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
    with pytest.raises(ArenaCalibrationError, match=r"broken.json: not valid JSON: line 3"):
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
    on_tag = RobotPoses(np.array([-506.5]), np.array([-394.5]), np.zeros(1), np.array([1]))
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


@pytest.mark.parametrize("camera_height_mm", [30.0, 34.0, 0.0, -5.0, float("nan")])
def test_a_camera_at_or_below_the_tags_is_refused(camera_height_mm):
    """30 mm against 34 mm tags used to give mirrored, shrunk poses without an error."""
    found = TagDetector(DetectorConfig(corner_refinement="subpix")).detect(
        VirtualCamera(seed=0).render(empty_state())
    )
    with pytest.raises(ArenaCalibrationError, match="camera_height_mm"):
        calibrate_arena(
            found, (1920, 1080), camera_height_mm=camera_height_mm, tag_height_mm=TAG_HEIGHT_MM
        )


def test_a_negative_or_nan_tag_height_is_refused():
    found = TagDetector().detect(VirtualCamera(seed=0).render(empty_state()))
    for height in (-1.0, float("nan")):
        with pytest.raises(ArenaCalibrationError, match="tag_height_mm"):
            calibrate_arena(found, (1920, 1080), camera_height_mm=1500, tag_height_mm=height)


def _calibration_file(tmp_path, calibration, **changes):
    data = {**json.loads(calibration.model_dump_json()), **changes}
    path = tmp_path / "arena.json"
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (
            {"homography": [[1, 0, 0], [0, 1, 0]]},
            r"homography\[2\]: Field required",
        ),
        (
            {"homography": [[1, 2, 3, 4], [0, 1, 0], [0, 0, 1]]},
            r"homography\[0\]: Tuple should have at most 3 items",
        ),
        ({"homography": [[1, 2, 0], [2, 4, 0], [0, 0, 0]]}, r"homography: the matrix is singular"),
        ({"camera_centre_mm": [0, 0, 30]}, r"camera .*30 mm up.* must be above the robots' tags"),
        ({"tag_height_mm": -3}, r"tag_height_mm: Input should be greater than or equal to 0"),
        ({"image_size": [0, 1080]}, r"image_size: width and height must be at least 1 px"),
        ({"reprojection_error_mm": "NaN"}, r"reprojection_error_mm"),
    ],
)
def test_a_calibration_file_with_a_wrong_matrix_or_camera_is_refused(
    tmp_path, calibration, changes, message
):
    path = _calibration_file(tmp_path, calibration, **changes)
    with pytest.raises(ArenaCalibrationError, match=message) as caught:
        ArenaCalibration.load(path)
    assert str(path) in str(caught.value)


def test_calibration_layout_and_intrinsics_files_that_are_not_utf8_name_the_file(tmp_path):
    from vision_tracker.arena import load_intrinsics

    path = tmp_path / "latin1"
    path.write_bytes(b'{"version": 1, "note": "\xe9"}')
    for load in (ArenaCalibration.load, load_layout, load_intrinsics):
        with pytest.raises(ArenaCalibrationError, match=r"latin1: line 1: not UTF-8 text"):
            load(path)


@pytest.mark.parametrize(
    ("matrix", "message"),
    [
        ([[1000, 0, 960], [0, 1000, 540]], "camera_matrix"),
        ([[0, 0, 960], [0, 1000, 540], [0, 0, 1]], "focal lengths"),
        ([[1000, 0, 960], [0, 1000, 540], [0, 1, 1]], r"\[0, 0, 1\]"),
    ],
)
def test_intrinsics_with_an_impossible_camera_matrix_are_refused(tmp_path, matrix, message):
    from vision_tracker.arena import load_intrinsics

    path = tmp_path / "lens.json"
    path.write_text(json.dumps({"camera_matrix": matrix, "image_size": [1920, 1080]}))
    with pytest.raises(ArenaCalibrationError, match=message):
        load_intrinsics(path)
    path.write_text(
        json.dumps(
            {
                "camera_matrix": [[1000, 0, 960], [0, 1000, 540], [0, 0, 1]],
                "dist_coeffs": [0.1, 0.0, 0.0],
                "image_size": [1920, 1080],
            }
        )
    )
    with pytest.raises(ArenaCalibrationError, match="dist_coeffs: takes 4, 5, 8, 12 or 14"):
        load_intrinsics(path)


def test_a_height_at_or_above_the_camera_cannot_be_mapped(calibration):
    top = calibration.camera_centre_mm[2]
    for height in (top, top + 10):
        with pytest.raises(ArenaCalibrationError, match="not between the floor and the camera"):
            calibration.to_arena(np.zeros((1, 2)), height)
        with pytest.raises(ArenaCalibrationError, match="not between the floor and the camera"):
            calibration.to_pixels(np.zeros((1, 2)), height)

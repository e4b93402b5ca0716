"""The virtual camera draws what it is told, where a pinhole camera would see it, reproducibly.

Its fast path (only robot patches redrawn) must give the whole-frame reference's pixels.
"""

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_backend.virtual_lab.camera import (
    CameraModel,
    CameraRenderError,
    Imaging,
    RobotPoses,
    VirtualCamera,
)
from tests.vision_tracker.scenes import calibrated, grid_state
from vision_tracker.pipeline import TrackingPipeline
from vision_tracker.roster import Roster
from vision_tracker.tag_detector import DetectorConfig, TagDetector

SMALL = CameraModel(width_px=480, height_px=270)


def one_robot(theta=0.0, tag=3):
    return RobotPoses(np.array([40.0]), np.array([-30.0]), np.array([theta]), np.array([tag]))


def test_frames_are_deterministic_for_a_seed():
    noisy = Imaging(noise_sigma=8, blur_sigma_px=0.7)
    a = VirtualCamera(SMALL, imaging=noisy, seed=4).render(one_robot(), 5)
    b = VirtualCamera(SMALL, imaging=noisy, seed=4).render(one_robot(), 5)
    c = VirtualCamera(SMALL, imaging=noisy, seed=5).render(one_robot(), 5)
    d = VirtualCamera(SMALL, imaging=noisy, seed=4).render(one_robot(), 6)
    assert a.dtype == np.uint8 and a.shape == (270, 480)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c) and not np.array_equal(a, d)


def test_a_tag_heading_along_plus_x_points_right_in_a_nadir_image():
    camera = VirtualCamera(seed=0)
    detector = cv2.aruco.ArucoDetector(
        cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11),
        cv2.aruco.DetectorParameters(),
    )
    for theta, expected in ((0.0, (1, 0)), (np.pi / 2, (0, -1))):  # arena y up is image y down
        corners, ids, _ = detector.detectMarkers(camera.render(one_robot(theta)))
        quad = np.asarray(corners)[np.asarray(ids).ravel() == 3].reshape(4, 2)
        axis = (quad[1] + quad[2] - quad[0] - quad[3]) / 2
        assert np.allclose(axis / np.linalg.norm(axis), expected, atol=0.02)


def test_the_robot_tag_lands_on_its_projected_position():
    camera = VirtualCamera(CameraModel(tilt_deg=5, dist_coeffs=(-0.1, 0.02, 0, 0, 0)), seed=0)
    image = camera.render(one_robot())
    detector = cv2.aruco.ArucoDetector(
        cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11),
        cv2.aruco.DetectorParameters(),
    )
    corners, ids, _ = detector.detectMarkers(image)
    centre = np.asarray(corners)[np.asarray(ids).ravel() == 3].reshape(4, 2).mean(axis=0)
    truth = camera.project(np.array([[40.0, -30.0, camera.scene.tag_height_mm]]))[0]
    assert np.linalg.norm(centre - truth) < 0.5


def test_light_and_exposure_change_brightness():
    plain = VirtualCamera(SMALL).render(one_robot())
    dim = VirtualCamera(SMALL, imaging=Imaging(exposure=0.5, vignetting=0.5)).render(one_robot())
    assert dim.mean() < 0.6 * plain.mean()
    assert dim[0, 0] < dim[135, 240] * 0.8  # darker in the corner than in the centre


def test_the_frame_stream_carries_times():
    camera = VirtualCamera(SMALL)
    frames = list(camera.frames([(0.25, one_robot()), (0.5, one_robot(1.0))]))
    assert [(f.t_s, f.index) for f in frames] == [(0.25, 0), (0.5, 1)]


def test_mismatched_world_arrays_are_an_error():
    bad = RobotPoses(np.zeros(2), np.zeros(3), np.zeros(2), np.arange(2))
    with pytest.raises(CameraRenderError, match="differ in length"):
        VirtualCamera(SMALL).render(bad)
    with pytest.raises(CameraRenderError, match="tag id 587 does not exist in DICT_APRILTAG_36h11"):
        VirtualCamera(SMALL).render(one_robot(tag=587))


LENS = dict(tilt_deg=3.0, yaw_deg=2.0, dist_coeffs=(-0.08, 0.02, 0, 0, 0))
FLAWS = Imaging(blur_sigma_px=1.0, noise_sigma=5.0, vignetting=0.3, light_gradient=0.2)


def crowded_state():
    """30 robots on a grid, plus robots touching, at the frame's edges and on a corner tag."""
    grid = grid_state(30, seed=6)
    x = np.concatenate([grid.x_mm, [0.0, 33.0, -560.0, 560.0, -506.0, 300.0]])
    y = np.concatenate([grid.y_mm, [400.0, 400.0, 0.0, -100.0, -394.0, 470.0]])
    theta = np.concatenate([grid.theta_rad, [0.3, 2.0, -1.0, 0.8, 0.5, 1.5]])
    return RobotPoses(x, y, theta, np.arange(36))


@pytest.mark.parametrize(
    ("model", "imaging"),
    [(CameraModel(), Imaging()), (CameraModel(fit_margin=1.08, **LENS), FLAWS)],
    ids=["clean", "lens-blur-light-noise"],
)
def test_the_patch_render_equals_the_whole_frame_reference(model, imaging):
    """Redrawing only the robots' patches gives the whole-frame render's pixels and poses."""
    camera = VirtualCamera(model, imaging=imaging, seed=2)
    state = crowded_state()
    camera.render(grid_state(10, seed=9), 0)  # a frame before must leave no trace
    fast, full = camera.render(state, 7), camera.render_reference(state, 7)
    diff = np.abs(fast.astype(np.int16) - full)
    assert diff.mean() < 0.01 and diff.max() <= 2  # float rounding at most
    detector = TagDetector(DetectorConfig(corner_refinement="subpix"))
    a, b = detector.detect(fast), detector.detect(full)
    assert sorted(a.ids.tolist()) == sorted(b.ids.tolist())
    calibration = calibrated(camera, use_intrinsics=bool(model.tilt_deg))
    pose_a, pose_b = (
        TrackingPipeline(calibration, Roster.from_tags(list(range(36))))
        .process_image(image, 0.0)
        .poses
        for image in (fast, full)
    )
    seen = pose_a.state == 1
    assert seen.sum() >= 30 and np.array_equal(seen, pose_b.state == 1)
    gap = np.hypot(pose_a.x_mm - pose_b.x_mm, pose_a.y_mm - pose_b.y_mm)[seen]
    assert gap.max() < 0.2


@settings(max_examples=25, deadline=None)
@given(
    x=st.lists(st.floats(-700, 700), min_size=1, max_size=6),
    y=st.floats(-520, 520),
    theta=st.floats(-np.pi, np.pi),
)
def test_patches_match_the_reference_anywhere_in_view(x, y, theta):
    """Robots anywhere, clipped by the frame edge or overlapping, render as the reference does."""
    camera = VirtualCamera(CameraModel(width_px=480, height_px=270, **LENS), imaging=FLAWS)
    n = len(x)
    state = RobotPoses(np.array(x), np.full(n, y), theta + np.arange(n), np.arange(n))
    diff = np.abs(camera.render(state, 1).astype(np.int16) - camera.render_reference(state, 1))
    assert diff.max() <= 2


def test_sensor_noise_has_the_asked_spread_and_changes_each_frame():
    clean = VirtualCamera(SMALL).render(one_robot())
    noisy = VirtualCamera(SMALL, imaging=Imaging(noise_sigma=4.0), seed=1)
    a, b = noisy.render(one_robot(), 0), noisy.render(one_robot(), 1)
    floor = clean == 205  # the plain floor, far from any clipping
    noise = a.astype(np.float64)[floor] - 205
    assert abs(noise.mean()) < 0.1 and 3.8 < noise.std() < 4.2
    assert np.corrcoef(noise, b.astype(np.float64)[floor] - 205)[0, 1] < 0.05

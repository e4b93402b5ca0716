"""The virtual camera draws what it is told, where a pinhole camera would see it, reproducibly."""

import cv2
import numpy as np
import pytest

from sim_backend.virtual_lab.camera import (
    CameraModel,
    CameraRenderError,
    Imaging,
    VirtualCamera,
    WorldState,
)

SMALL = CameraModel(width_px=480, height_px=270)


def one_robot(theta=0.0, tag=3):
    return WorldState(np.array([40.0]), np.array([-30.0]), np.array([theta]), np.array([tag]))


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
    bad = WorldState(np.zeros(2), np.zeros(3), np.zeros(2), np.arange(2))
    with pytest.raises(CameraRenderError, match="differ in length"):
        VirtualCamera(SMALL).render(bad)
    with pytest.raises(CameraRenderError, match="tag id 587 does not exist in DICT_APRILTAG_36h11"):
        VirtualCamera(SMALL).render(one_robot(tag=587))

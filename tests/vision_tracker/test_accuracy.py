"""Poses from rendered frames match the known truth, clean and degraded (spec bounds)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_backend.virtual_lab.camera import CameraModel, Imaging, RobotPoses, VirtualCamera
from tests.vision_tracker.scenes import DEGRADED, calibrated, grid_state, pose_errors, rms
from vision_tracker.pipeline import TrackingPipeline
from vision_tracker.roster import Roster

CASES = {
    "clean": (CameraModel(), Imaging(), False, 1.0, 2.0),
    "blur-noise-light": (CameraModel(), DEGRADED, False, 2.0, 4.0),
    "tilted": (
        CameraModel(tilt_deg=4, yaw_deg=3, fit_margin=1.1),
        Imaging(noise_sigma=3),
        False,
        2.0,
        4.0,
    ),
    "distorted": (CameraModel(dist_coeffs=(-0.12, 0.03, 0, 0, 0)), DEGRADED, True, 2.0, 4.0),
}


def track_one(camera: VirtualCamera, state: RobotPoses, use_intrinsics: bool = False):
    pipeline = TrackingPipeline(
        calibrated(camera, use_intrinsics), Roster.from_tags(list(state.tag_ids))
    )
    return pipeline.process_image(camera.render(state, 1), t_s=0.0)


@pytest.mark.parametrize("case", CASES)
def test_pose_errors_within_bounds(case):
    model, imaging, use_intrinsics, max_mm, max_deg = CASES[case]
    camera = VirtualCamera(model, imaging=imaging, seed=3)
    state = grid_state(30, seed=1)
    result = track_one(camera, state, use_intrinsics)
    error_mm, error_rad = pose_errors(result.poses, state)
    assert len(error_mm) >= 27, f"only {len(error_mm)} of 30 robots seen"
    assert rms(error_mm) <= max_mm
    assert np.degrees(rms(error_rad)) <= max_deg


def test_without_parallax_correction_the_error_is_large():
    """The correction matters: ignoring the 34 mm tag height costs several millimetres."""
    camera = VirtualCamera(seed=3)
    state = grid_state(20, seed=2)
    calibration = calibrated(camera).model_copy(update={"tag_height_mm": 0.0})
    pipeline = TrackingPipeline(calibration, Roster.from_tags(list(state.tag_ids)))
    error_mm, _ = pose_errors(pipeline.process_image(camera.render(state), 0.0).poses, state)
    assert rms(error_mm) > 4.0


def test_touching_robots_and_robots_at_the_arena_edge():
    camera = VirtualCamera(seed=5)
    # three robots in a row, bodies touching (33 mm apart), and robots against each arena edge
    x = np.array([0.0, 33.0, 66.0, -540.0, 540.0, 100.0, -100.0])
    y = np.array([0.0, 0.0, 0.0, 0.0, 0.0, -427.0, 427.0])
    theta = np.array([0.3, -2.0, 1.2, 0.0, np.pi / 2, -np.pi / 2, 3.0])
    state = RobotPoses(x, y, theta, np.arange(len(x)))
    error_mm, error_rad = pose_errors(track_one(camera, state).poses, state)
    assert len(error_mm) == len(x)
    assert error_mm.max() < 1.0
    assert np.degrees(np.abs(error_rad)).max() < 2.0


@pytest.fixture(scope="module")
def clean_pipeline_parts():
    camera = VirtualCamera(seed=11)
    return camera, calibrated(camera)


@settings(max_examples=12, deadline=None)
@given(
    st.floats(-440, 440),
    st.floats(-320, 320),
    st.floats(-np.pi, np.pi),
    st.integers(0, 582),
)
def test_any_single_pose_is_recovered(clean_pipeline_parts, x, y, theta, tag):
    """Anywhere clear of the corner tags, at any heading, with any robot tag id."""
    camera, calibration = clean_pipeline_parts
    state = RobotPoses(np.array([x]), np.array([y]), np.array([theta]), np.array([tag]))
    pipeline = TrackingPipeline(calibration, Roster.from_tags([tag]))
    error_mm, error_rad = pose_errors(
        pipeline.process_image(camera.render(state), 0.0).poses, state
    )
    assert len(error_mm) == 1
    assert error_mm[0] < 1.0 and np.degrees(abs(error_rad[0])) < 2.0

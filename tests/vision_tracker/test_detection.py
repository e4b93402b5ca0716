"""Detection: both OpenCV generations' return shapes, regions equal to the whole frame, cut tags."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from sim_backend.virtual_lab.camera import RobotPoses, VirtualCamera
from tests.vision_tracker.scenes import TAG_HEIGHT_MM, grid_state
from vision_tracker.tag_detector import DetectorConfig, TagDetector, normalise


def quads(n, seed=0):
    return np.random.default_rng(seed).uniform(0, 1000, (n, 4, 2)).astype(np.float32)


def test_opencv_4_and_5_return_shapes_give_the_same_detections():
    corners = quads(3)
    ids = np.array([7, 2, 5])
    as_411 = normalise([c.reshape(1, 4, 2) for c in corners], ids.reshape(-1, 1).astype(np.int32))
    as_5x = normalise(tuple(c.reshape(1, 4, 2) for c in corners), ids.astype(np.int32))
    for found in (as_411, as_5x):
        assert found.ids.tolist() == [2, 5, 7]
        assert np.array_equal(found.corners, corners[[1, 2, 0]].astype(np.float64))
    assert len(normalise((), None)) == 0
    assert len(normalise((), np.zeros(0, np.int32))) == 0


@settings(max_examples=30, deadline=None)
@given(st.lists(st.integers(0, 586), min_size=1, max_size=20))
def test_normalised_detections_are_sorted_and_keep_their_corners(ids):
    corners = quads(len(ids), seed=len(ids))
    found = normalise([c[None] for c in corners], np.array(ids).reshape(-1, 1))
    assert found.ids.tolist() == sorted(ids)
    for tag_id, quad in zip(found.ids, found.corners, strict=True):
        assert any(
            np.array_equal(quad, c) for c, i in zip(corners, ids, strict=True) if i == tag_id
        )


def test_unknown_family_suggests_the_nearest():
    with pytest.raises(ValidationError, match="did you mean 'DICT_APRILTAG_36h11'"):
        DetectorConfig(family="DICT_APRILTAG_36H11")
    with pytest.raises(ValidationError, match="odd"):
        DetectorConfig(threshold_window_px=(4, 9))


@pytest.fixture(scope="module")
def scene():
    camera = VirtualCamera(seed=1)
    state = grid_state(30, seed=6)
    return camera, state, camera.render(state)


def test_tags_are_found_where_the_camera_put_them(scene):
    camera, state, image = scene
    found = TagDetector().detect(image)
    robots = found.ids < 30
    assert found.ids[robots].tolist() == list(range(30))
    truth = camera.project(np.column_stack([state.x_mm, state.y_mm, np.full(30, TAG_HEIGHT_MM)]))
    assert np.abs(found.centres[robots] - truth).max() < 0.5
    assert set(found.ids[~robots].tolist()) == {583, 584, 585, 586}


def test_searching_regions_finds_what_the_whole_frame_search_finds(scene):
    camera, state, image = scene
    detector = TagDetector()
    whole = detector.detect(image)
    points = whole.centres[whole.ids < 30] + np.random.default_rng(0).uniform(-6, 6, (30, 2))
    near = detector.detect_near(image, points)
    assert near.ids.tolist() == list(range(30))
    assert np.abs(near.corners - whole.corners[whole.ids < 30]).max() < 0.05


def test_a_tag_cut_by_the_frame_edge_is_not_mistaken(scene):
    camera = scene[0]
    visible_half_mm = (
        camera.camera.height_mm * (camera.camera.height_px / 2) / camera.camera_matrix[1, 1]
    )
    # robot 0 sits so the frame edge cuts through its tag; robot 1 is whole, nearby
    y_cut = visible_half_mm * (1500 - TAG_HEIGHT_MM) / 1500 - 2
    state = RobotPoses(
        np.array([100.0, 100.0]), np.array([y_cut, y_cut - 60]), np.zeros(2), np.array([0, 1])
    )
    found = TagDetector().detect(camera.render(state))
    assert 0 not in found.ids.tolist()
    assert 1 in found.ids.tolist()

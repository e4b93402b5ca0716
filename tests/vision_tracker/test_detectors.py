"""The three detectors on rendered hard frames whose every tag corner is known."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from sim_backend.virtual_lab.camera import ArenaScene, VirtualCamera
from sim_backend.virtual_lab.hard_frames import hard_frames
from tests.vision_tracker.scenes import calibrated, grid_state
from vision_tracker.corners import refine_edges
from vision_tracker.pipeline import TrackingPipeline
from vision_tracker.roster import Roster
from vision_tracker.tag_detector import DetectorConfig, TagDetector


def detector(kind: str, **settings) -> TagDetector:
    return TagDetector(DetectorConfig(detector=kind, **settings))


@pytest.fixture(scope="module")
def frames():
    return {case: hard_frames(case, frames=1, seed=1)[0] for case in ("standard", "small_tags")}


def robot_ids(frame) -> set[int]:
    return set(frame.ids[frame.robot].tolist())


@pytest.mark.parametrize("kind", ["aruco", "apriltag3", "auto"])
def test_every_detector_reads_every_tag_of_a_clean_frame_to_a_tenth_of_a_pixel(frames, kind):
    frame = frames["standard"]
    found = detector(kind).detect(frame.image, expected=frame.ids[frame.robot])
    score = frame.score(found.ids, found.corners)
    assert (score.found, score.wrong_ids) == (score.tags, 0)
    assert set(found.ids.tolist()) == set(frame.ids.tolist())  # the corner tags too
    assert np.sqrt(score.corner_sq_errors.mean()) < 0.1


def test_apriltag3_corners_follow_our_order_and_pixel_centres(frames):
    frame = frames["standard"]
    mine = detector("aruco", corner_refinement="none").detect(frame.image)
    theirs = detector("apriltag3", corner_refinement="none").detect(frame.image)
    assert mine.ids.tolist() == theirs.ids.tolist()
    # unrefined aruco corners scatter about half a pixel, but not on average
    offset = (theirs.corners - mine.corners).reshape(-1, 2)
    assert np.abs(offset.mean(axis=0)).max() < 0.1
    assert np.abs(offset).max() < 1.5


def test_apriltag3_reads_the_small_tags_that_aruco_misses(frames):
    frame = frames["small_tags"]
    truth = robot_ids(frame)
    by_aruco = set(detector("aruco").detect(frame.image).ids.tolist()) & truth
    by_apriltag3 = set(detector("apriltag3").detect(frame.image).ids.tolist()) & truth
    assert by_apriltag3 == truth
    assert len(by_aruco) < len(truth)


@pytest.mark.parametrize("case", ["small_tags", "highlight", "occluded_edge"])
def test_auto_finds_what_either_detector_finds(case):
    frame = hard_frames(case, frames=1, seed=5)[0]
    expected = frame.ids[frame.robot]
    each = [set(detector(k).detect(frame.image).ids.tolist()) for k in ("aruco", "apriltag3")]
    auto = detector("auto").detect(frame.image, expected=expected)
    assert set(auto.ids.tolist()) >= each[0] | each[1]
    assert frame.score(auto.ids, auto.corners).wrong_ids == 0


def test_auto_reads_in_regions_what_apriltag3_reads_there(frames):
    frame = frames["small_tags"]
    centres = frame.corners_px[frame.robot].mean(axis=1)
    expected = frame.ids[frame.robot]
    near = {
        kind: detector(kind).detect_near(frame.image, centres, 48, expected)
        for kind in ("aruco", "apriltag3", "auto")
    }
    assert set(near["auto"].ids.tolist()) >= set(near["apriltag3"].ids.tolist())
    assert set(near["auto"].ids.tolist()) > set(near["aruco"].ids.tolist())


@pytest.mark.parametrize("case", ["motion_blur", "defocus"])
def test_edge_corners_hold_on_blurred_tags(case):
    frame = hard_frames(case, frames=1, seed=2)[0]
    found = detector("aruco", corner_refinement="none").detect(frame.image)
    before = frame.score(found.ids, found.corners)
    after = frame.score(found.ids, refine_edges(frame.image, found.corners))
    assert after.found == before.found > 0.9 * before.tags
    assert np.sqrt(after.corner_sq_errors.mean()) < 0.35
    assert after.corner_sq_errors.mean() < 0.25 * before.corner_sq_errors.mean()


def test_a_family_apriltag3_lacks_is_refused_unless_aruco_is_chosen():
    with pytest.raises(ValidationError, match="has no 36h10 family"):
        DetectorConfig(family="DICT_APRILTAG_36h10")
    assert DetectorConfig(family="DICT_APRILTAG_36h10", detector="aruco").detector == "aruco"


@pytest.fixture(scope="module")
def foreign_scene():
    """A frame whose robots (tags 0..9) carry 25h9 tags beside one of 36h11 tags 0..9 at the
    same places, and the arena calibration of that camera."""
    state = grid_state(10, seed=4)
    camera = VirtualCamera(seed=2)
    foreign = VirtualCamera(
        seed=2, scene=ArenaScene(family="DICT_APRILTAG_25h9", corner_tag_ids=(30, 31, 32, 33))
    )
    return calibrated(camera), camera.render(state), foreign.render(state)


@settings(
    max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    kind=st.sampled_from(["aruco", "apriltag3", "auto"]),
    roster=st.sets(st.integers(0, 14), min_size=1, max_size=10),
)
def test_a_tag_outside_the_roster_or_the_family_never_becomes_a_robot(foreign_scene, kind, roster):
    calibration, own, foreign = foreign_scene
    for image, in_view in ((own, set(range(10))), (foreign, set())):
        pipeline = TrackingPipeline(
            calibration, Roster.from_tags(sorted(roster)), DetectorConfig(detector=kind)
        )
        poses = pipeline.process_image(image, 0.0).poses
        assert set(poses.uid[poses.state == 1].tolist()) == roster & in_view


def test_edge_corners_of_a_tag_do_not_depend_on_how_many_are_refined_at_once(frames):
    frame = frames["standard"]
    quads = np.repeat(frame.corners_px + 0.3, 40, axis=0)  # 1360 tags: past cv2.remap's limit
    together = refine_edges(frame.image, quads)
    alone = np.concatenate([refine_edges(frame.image, quads[k : k + 7]) for k in range(0, 1360, 7)])
    assert np.allclose(together, alone)
    assert np.abs(together - np.repeat(frame.corners_px, 40, axis=0)).max() < 0.15

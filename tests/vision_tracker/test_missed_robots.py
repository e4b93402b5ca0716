"""Between full scans the tracker also looks for the robots a full scan missed."""

import numpy as np
import pytest

from sim_backend.virtual_lab.camera import RobotPoses, VirtualCamera
from tests.vision_tracker.scenes import calibrated, grid_state
from vision_tracker.pipeline import TrackingPipeline
from vision_tracker.roster import Roster
from vision_tracker.tag_detector import DetectorConfig
from vision_tracker.tracker import TrackerConfig

FPS = 30.0


@pytest.fixture(scope="module")
def scene():
    camera = VirtualCamera(seed=3)
    return camera, calibrated(camera), grid_state(8, seed=9)


def without(state: RobotPoses, robot: int) -> RobotPoses:
    keep = np.arange(len(state.tag_ids)) != robot
    return RobotPoses(
        state.x_mm[keep], state.y_mm[keep], state.theta_rad[keep], state.tag_ids[keep]
    )


def seen_at(pipeline, images) -> list[set[int]]:
    seen = []
    for k, image in enumerate(images):
        poses = pipeline.process_image(image, k / FPS).poses
        seen.append(set(poses.uid[poses.state == 1].tolist()))
    return seen


@pytest.mark.parametrize("kind", ["aruco", "auto"])
def test_a_tag_the_full_scan_could_not_read_is_read_in_the_next_frame(scene, kind):
    camera, calibration, state = scene
    clean = camera.render(state)
    glared = clean.copy()
    centre = camera.tag_corners_px(state)[2].mean(axis=0).round().astype(int)
    glared[centre[1] - 5 : centre[1] + 6, centre[0] - 5 : centre[0] + 6] = 255  # glare on tag 2
    pipeline = TrackingPipeline(
        calibration, Roster.from_tags(list(range(8))), DetectorConfig(detector=kind)
    )
    seen = seen_at(pipeline, [glared, clean, clean])
    assert 2 not in seen[0] and len(seen[0]) == 7
    assert seen[1] == set(range(8))  # well before the next full scan (frame 15)


def test_a_lost_robot_is_found_where_it_was_lost_before_the_next_full_scan(scene):
    camera, calibration, state = scene
    images = [camera.render(state)] + [camera.render(without(state, 5))] * 6
    images += [camera.render(state)] * 2
    pipeline = TrackingPipeline(
        calibration, Roster.from_tags(list(range(8))), tracker=TrackerConfig(lost_after_s=0.1)
    )
    events = []
    for k, image in enumerate(images):
        result = pipeline.process_image(image, k / FPS)
        events += [(k, e.kind, e.uid) for e in result.events if e.kind in ("lost", "reacquired")]
    assert [e for e in events if e[2] == 5] == [(4, "lost", 5), (7, "reacquired", 5)]

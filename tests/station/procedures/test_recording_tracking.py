"""Trails keep each robot's recent positions in order, with unknown uids ignored, broken
where a robot was not tracked."""

import numpy as np

from station.procedures.recording import Trails, log_tracked_frame, open_recording, read_entities
from vision_tracker.frames import Frame
from vision_tracker.pipeline import TrackedFrame
from vision_tracker.tag_detector import Detections
from vision_tracker.tracker import LOST, Tracker, TrackerConfig


def test_trails_are_ordered_oldest_first_and_bounded():
    trails = Trails(np.array([7, 3]), length=3)
    for k in range(5):
        trails.push(np.array([3, 7, 99]), np.array([k, 10.0 + k, 0.0]), np.zeros(3))
    strips, uids = trails.strips()
    assert uids.tolist() == [3, 7]
    assert strips[0][:, 0].tolist() == [2.0, 3.0, 4.0]
    assert strips[1][:, 0].tolist() == [12.0, 13.0, 14.0]


def test_a_robot_missing_from_frames_leaves_a_shorter_trail():
    trails = Trails(np.array([1, 2]), length=4)
    trails.push(np.array([1, 2]), np.array([0.0, 5.0]), np.zeros(2))
    trails.push(np.array([1]), np.array([1.0]), np.zeros(1))
    trails.push(np.array([1]), np.array([2.0]), np.zeros(1))
    strips, uids = trails.strips()
    assert uids.tolist() == [1]  # robot 2 has a single point: no line yet
    assert strips[0][:, 0].tolist() == [0.0, 1.0, 2.0]


def test_a_gap_in_the_frames_breaks_the_trail():
    trails = Trails(np.array([4]), length=6)
    for x in (0.0, 1.0, np.nan, 3.0, 4.0, np.nan):
        trails.push(np.array([4]), np.array([x]), np.zeros(1))
    trails.push(np.array([4]), np.array([6.0]), np.zeros(1))  # the oldest point drops out
    strips, uids = trails.strips()
    assert uids.tolist() == [4]  # [1] and [6] alone draw no line
    assert [s[:, 0].tolist() for s in strips] == [[3.0, 4.0]]


def test_a_lost_robot_s_trail_in_the_recording_is_broken_where_it_was_lost(tmp_path):
    """Robot 1 drives along x, is not detected for 3 s (lost after 1 s), then is seen again."""
    tracker = Tracker(np.array([1, 2]), config=TrackerConfig(lost_after_s=1.0))
    trails = Trails(tracker.uids)
    states = []
    with open_recording(tmp_path / "tracking.rrd") as stream:
        for k in range(12):
            t_s = 0.5 * k
            rows = np.array([1] if 3 <= k <= 8 else [0, 1])
            poses = np.array([[10.0 * t_s, 0.0, 0.0], [0.0, 10.0 * t_s, 0.0]])[rows]
            batch, events = tracker.update(t_s, rows, poses, tick=k)
            states.append(batch.state[0])
            frame = Frame(np.zeros((8, 8), np.uint8), t_s, k)
            tracked = TrackedFrame(
                frame, Detections.empty(), np.zeros(0, np.int64), batch, tuple(events), True
            )
            log_tracked_frame(stream, tracked, trails, log_image=False)
    assert LOST in states
    logged = read_entities(tmp_path / "tracking.rrd")["/arena/trails"]
    strips = logged.column("LineStrips2D:strips").to_pylist()[-1]
    labels = logged.column("LineStrips2D:labels").to_pylist()[-1]
    robot_1 = [
        np.array(strip)[:, 0] for strip, label in zip(strips, labels, strict=True) if label == "1"
    ]
    assert len(robot_1) == 2
    before, after = robot_1
    assert before.max() < 20.0 and after.tolist() == [45.0, 50.0, 55.0]
    robot_2 = [strip for strip, label in zip(strips, labels, strict=True) if label == "2"]
    assert len(robot_2) == 1 and len(robot_2[0]) == 12  # always seen: one unbroken trail

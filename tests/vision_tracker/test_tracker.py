"""The tracker keeps identities through missed frames, rejects jumps, loses and re-acquires robots."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_backend.virtual_lab.camera import RobotPoses, VirtualCamera
from tests.vision_tracker.scenes import calibrated, grid_state
from vision_tracker.pipeline import TrackingPipeline, TrajectoryTable
from vision_tracker.roster import Roster
from vision_tracker.tracker import LOST, PREDICTED, SEEN, Tracker, TrackerConfig


def moving(t: float, n: int = 3) -> np.ndarray:
    """Poses (n, 3) of robots driving along +x at 10 mm/s from x = 0, 50, 100 mm."""
    x = 50.0 * np.arange(n) + 10.0 * t
    return np.column_stack([x, np.zeros(n), np.zeros(n)])


def test_missed_frames_are_predicted_from_recent_motion():
    tracker = Tracker(np.array([7, 8, 9]))
    for k in range(10):
        tracker.update(k * 0.1, np.arange(3), moving(k * 0.1))
    batch, events = tracker.update(1.0, np.array([0, 2]), moving(1.0)[[0, 2]])
    assert events == []
    assert batch.uid.tolist() == [7, 8, 9]
    assert batch.state.tolist() == [SEEN, PREDICTED, SEEN]
    assert abs(batch.x_mm[1] - moving(1.0)[1, 0]) < 0.5


def test_a_jump_farther_than_a_robot_can_move_is_rejected():
    tracker = Tracker(np.array([1, 2]), config=TrackerConfig(max_speed_mm_s=40, jump_margin_mm=10))
    tracker.update(0.0, np.arange(2), moving(0.0, 2))
    wild = moving(0.1, 2)
    wild[1, 0] += 200.0
    batch, events = tracker.update(0.1, np.arange(2), wild)
    assert [e.kind for e in events] == ["rejected_jump"]
    assert events[0].uid == 2
    assert batch.state.tolist() == [SEEN, PREDICTED]
    assert abs(batch.x_mm[1] - 50.0) < 1.0


def test_lost_after_the_timeout_and_reacquired_when_seen():
    tracker = Tracker(np.array([4]), config=TrackerConfig(lost_after_s=1.0))
    tracker.update(0.0, np.array([0]), np.array([[0.0, 0.0, 0.0]]))
    batch, _ = tracker.update(0.5, np.zeros(0, int), np.zeros((0, 3)))
    assert batch.state.tolist() == [PREDICTED]
    batch, events = tracker.update(1.5, np.zeros(0, int), np.zeros((0, 3)))
    assert batch.state.tolist() == [LOST] and np.isnan(batch.x_mm[0])
    assert [e.kind for e in events] == ["lost"]
    # far away after the loss: accepted, since a lost robot has no prediction to jump from
    batch, events = tracker.update(3.0, np.array([0]), np.array([[300.0, 0.0, 1.0]]))
    assert batch.state.tolist() == [SEEN] and batch.x_mm[0] == 300.0
    assert [e.kind for e in events] == ["reacquired"]


def test_two_detections_of_one_tag_keep_the_one_nearest_the_prediction():
    tracker = Tracker(np.array([5]), tags=np.array([12]))
    tracker.update(0.0, np.array([0]), np.array([[0.0, 0.0, 0.0]]))
    batch, events = tracker.update(
        0.1, np.array([0, 0]), np.array([[400.0, 0.0, 0.0], [0.5, 0.0, 0.0]])
    )
    assert [e.kind for e in events] == ["duplicate_tag"] and events[0].tag == 12
    assert batch.x_mm.tolist() == [0.5]


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.lists(st.integers(0, 5), max_size=8), min_size=1, max_size=12),
    st.integers(0, 2**31),
)
def test_every_uid_at_most_once_per_frame_in_a_known_state(frames, seed):
    rng = np.random.default_rng(seed)
    tracker = Tracker(np.arange(100, 106))
    for k, rows in enumerate(frames):
        poses = rng.uniform(-500, 500, (len(rows), 3))
        batch, _ = tracker.update(k / 10, np.array(rows, dtype=int), poses)
        assert len(set(batch.uid.tolist())) == len(batch.uid)
        assert set(batch.state.tolist()) <= {SEEN, PREDICTED, LOST}
        lost = batch.state == LOST
        assert np.isnan(batch.x_mm[lost]).all() and not np.isnan(batch.x_mm[~lost]).any()


def test_rendered_sequence_with_dropped_frames_keeps_every_identity():
    """Robots vanish from some rendered frames; their identity and predicted poses survive."""
    camera = VirtualCamera(seed=2)
    start = grid_state(6, seed=4)
    roster = Roster.from_tags(list(start.tag_ids), [200 + t for t in start.tag_ids])
    pipeline = TrackingPipeline(calibrated(camera), roster, full_scan_every=4)
    table = TrajectoryTable(run=3)
    hidden = {3: [1], 4: [1, 4], 5: [1, 4], 8: [0, 1, 2, 3, 4, 5]}  # frame -> hidden robots
    for k in range(10):
        t = k / 5
        x = start.x_mm + 10 * t * np.cos(start.theta_rad)
        y = start.y_mm + 10 * t * np.sin(start.theta_rad)
        show = np.setdiff1d(np.arange(6), hidden.get(k, []))
        state = RobotPoses(x[show], y[show], start.theta_rad[show], start.tag_ids[show])
        result = pipeline.process_image(camera.render(state, k), t)
        table.add(result.poses)
        assert sorted(result.poses.uid.tolist()) == list(range(200, 206))
        names = dict(zip(result.poses.uid.tolist(), result.poses.state_names(), strict=True))
        for robot in range(6):
            expected = "predicted" if robot in hidden.get(k, []) else "seen"
            assert names[200 + robot] == expected, (k, robot)
            if expected == "predicted":
                row = list(result.poses.uid).index(200 + robot)
                assert (
                    np.hypot(result.poses.x_mm[row] - x[robot], result.poses.y_mm[row] - y[robot])
                    < 3
                )
    frame = table.to_frame()
    assert list(frame.columns) == [
        "run",
        "t_s",
        "tick",
        "uid",
        "x_mm",
        "y_mm",
        "theta_rad",
        "state",
    ]
    assert len(frame) == 60 and (frame.run == 3).all()
    assert frame.tick.max() == round(9 / 5 * 31)
    assert (frame.state == "predicted").sum() == 1 + 2 + 2 + 6


def test_live_stream_from_the_virtual_camera_with_a_callback():
    """The virtual camera's frames feed the pipeline directly; each result reaches the callback."""
    camera = VirtualCamera(seed=1)
    start = grid_state(3, seed=8)
    states = [(k / 10, start) for k in range(4)]
    pipeline = TrackingPipeline(calibrated(camera), Roster.from_tags([0, 1, 2]))
    heard, progressed = [], []
    results = list(
        pipeline.run(
            camera.frames(states), callback=heard.append, progress=progressed.append, max_frames=3
        )
    )
    assert heard == results and progressed == [1, 1, 1]
    assert [r.frame.t_s for r in results] == [0.0, 0.1, 0.2]
    assert [r.full_scan for r in results] == [True, False, False]
    assert all(sorted(r.poses.uid.tolist()) == [0, 1, 2] for r in results)


def test_repeated_jumps_of_one_robot_are_reported_once_and_counted():
    camera = VirtualCamera(seed=3)
    start = grid_state(2, seed=5)
    pipeline = TrackingPipeline(calibrated(camera), Roster.from_tags([0, 1]))
    pipeline.process_image(camera.render(start, 0), 0.0)
    far = RobotPoses(
        start.x_mm + np.array([150.0, 0.0]), start.y_mm, start.theta_rad, start.tag_ids
    )
    events = []
    for k in range(1, 4):
        # the full scan every frame sees robot 0 150 mm away, three times in 0.3 s
        pipeline.full_scan_every = 1
        events += pipeline.process_image(camera.render(far, k), k / 10).events
    assert [e.kind for e in events] == ["rejected_jump"] and events[0].uid == 0
    assert pipeline.rejected_jumps == {0: 3}


def test_a_full_scan_that_finds_no_robot_is_repeated_on_the_next_frame():
    """A blank frame (a camera glitch) on the full-scan cadence must not wait for the next one."""
    camera = VirtualCamera(seed=4)
    start = grid_state(3, seed=2)
    pipeline = TrackingPipeline(calibrated(camera), Roster.from_tags([0, 1, 2]), full_scan_every=3)
    blank = np.full((camera.camera.height_px, camera.camera.width_px), 128, np.uint8)
    images = [camera.render(start, 0), blank, blank, blank, camera.render(start, 4)]
    results = [pipeline.process_image(image, k / 10) for k, image in enumerate(images)]
    assert [r.full_scan for r in results] == [True, False, False, True, True]
    assert results[-1].poses.state.tolist() == [1, 1, 1]

"""The roster maps tags to robots; unknown tags are reported once, duplicated tags flagged."""

import numpy as np
import pytest

from sim_backend.virtual_lab.camera import RobotPoses, VirtualCamera
from tests.vision_tracker.scenes import calibrated, pose_errors
from vision_tracker.errors import RosterError
from vision_tracker.pipeline import TrackingPipeline
from vision_tracker.roster import Roster


def write(tmp_path, text):
    path = tmp_path / "roster.toml"
    path.write_text(text)
    return path


def test_roster_file_round_trip(tmp_path):
    path = write(
        tmp_path,
        "[[robot]]\ntag = 4\nuid = 40\nheading_offset_deg = 90\n\n[[robot]]\ntag = 9\nuid = 90\n",
    )
    roster = Roster.load(path)
    assert roster.uids.tolist() == [40, 90]
    assert np.allclose(roster.heading_offsets_rad, [np.pi / 2, 0])
    lookup = roster.lookup(np.array([9, 4, 5, 1000, -1]))
    assert lookup.index.tolist() == [1, 0, -1, -1, -1]
    again = Roster.load(roster.save(tmp_path / "copy.toml"))
    assert again.entries == roster.entries


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "[[robot]]\ntag = 1\nuid = 1\n[[robot]]\ntag = 2\nuid = 2\n[[robot]]\ntag = 1\nuid = 3\n",
            r"robot\[0\] and robot\[2\] both have tag 1",
        ),
        (
            "[[robot]]\ntag = 1\nuid = 5\n[[robot]]\ntag = 2\nuid = 5\n",
            r"robot\[0\] and robot\[1\] both have uid 5",
        ),
        ("[[robot]]\ntag = 1\nuid = 1\n[[robot]]\ntag = 2\nuid = -3\n", r"robot\[1\]\.uid"),
        ("[[robot]]\ntag = 1\nuid = 1\ncolour = 2\n", r"robot\[0\]\.colour: Extra inputs"),
        ("[[robot]\ntag = 1\n", r"line 1"),
    ],
)
def test_bad_roster_files_name_the_entry(tmp_path, text, message):
    path = write(tmp_path, text)
    with pytest.raises(RosterError, match=message) as caught:
        Roster.load(path)
    assert str(path) in str(caught.value)


def test_missing_roster_file(tmp_path):
    with pytest.raises(RosterError, match="cannot read roster file .*absent.toml"):
        Roster.load(tmp_path / "absent.toml")


@pytest.fixture(scope="module")
def camera():
    return VirtualCamera(seed=9)


@pytest.fixture(scope="module")
def calibration(camera):
    return calibrated(camera)


def test_heading_offset_turns_the_tag_heading_into_the_robot_heading(camera, calibration):
    heading = np.array([0.2, -1.0])
    offsets = np.array([90.0, -30.0])
    # each tag was stuck on turned by -offset, so tag heading = robot heading - offset
    tag_heading = heading - np.deg2rad(offsets)
    state = RobotPoses(
        np.array([-100.0, 150.0]), np.array([50.0, -80.0]), tag_heading, np.array([3, 8])
    )
    roster = Roster.from_tags([3, 8])
    roster = Roster(
        [
            e.model_copy(update={"heading_offset_deg": o})
            for e, o in zip(roster.entries, offsets, strict=True)
        ]
    )
    result = TrackingPipeline(calibration, roster).process_image(camera.render(state), 0.0)
    truth = RobotPoses(state.x_mm, state.y_mm, heading, state.tag_ids)
    _, error = pose_errors(result.poses, truth)
    assert np.degrees(np.abs(error)).max() < 2


def test_an_unknown_tag_is_reported_once_and_ignored(camera, calibration):
    state = RobotPoses(
        np.array([0.0, 200.0]), np.array([0.0, 100.0]), np.zeros(2), np.array([1, 77])
    )
    pipeline = TrackingPipeline(calibration, Roster.from_tags([1]))
    results = [pipeline.process_image(camera.render(state, k), k / 10) for k in range(3)]
    unknown = [e for r in results for e in r.events if e.kind == "unknown_tag"]
    assert len(unknown) == 1 and unknown[0].tag == 77 and "not in the roster" in unknown[0].message
    assert all(r.poses.uid.tolist() == [1] for r in results)
    assert 77 in results[0].detections.ids.tolist()  # seen, just not tracked


def test_two_tags_with_one_id_are_flagged_once(camera, calibration):
    state = RobotPoses(np.array([0.0, 300.0]), np.array([0.0, 0.0]), np.zeros(2), np.array([5, 5]))
    pipeline = TrackingPipeline(calibration, Roster.from_tags([5]))
    results = [pipeline.process_image(camera.render(state, k), k / 10) for k in range(3)]
    flagged = [e for r in results for e in r.events if e.kind == "duplicate_tag"]
    assert len(flagged) == 1 and flagged[0].tag == 5
    # never tracked before the twin appeared, so neither copy is trusted
    assert all(len(r.poses) == 0 for r in results)


def test_roster_tags_outside_the_family_or_on_the_corners_are_refused(calibration):
    with pytest.raises(RosterError, match="tag 600 is not a DICT_APRILTAG_36h11 id"):
        TrackingPipeline(calibration, Roster.from_tags([1, 600]))
    with pytest.raises(RosterError, match="tag 584 is a corner tag"):
        TrackingPipeline(calibration, Roster.from_tags([584]))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "[[robot]]\ntag = 100000000000\nuid = 1\n",
            r"robot\[0\]\.tag: Input should be less than or equal to 65535",
        ),
        (
            "[[robot]]\ntag = 1\nuid = 1\nheading_offset_deg = nan\n",
            r"robot\[0\]\.heading_offset_deg: is not a number \(NaN\)",
        ),
        (b"[[robot]]\ntag = 1 # \xff\n", r"line 2: not UTF-8 text \(byte 0xff\)"),
        ("", r"robot: Field required"),
        ("robot = 3\n", r"robot: Input should be a valid list"),
    ],
)
def test_a_huge_tag_nan_offset_or_wrong_bytes_is_refused_before_any_table_is_built(
    tmp_path, text, message
):
    """A tag like 100000000000 used to allocate a lookup table of hundreds of GiB first."""
    path = tmp_path / "roster.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(RosterError, match=message) as caught:
        Roster.load(path)
    assert str(path) in str(caught.value)

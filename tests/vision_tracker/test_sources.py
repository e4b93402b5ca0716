"""Frame sources: folders, video files, iterators of the frame contract, and clear open errors."""

import cv2
import numpy as np
import pytest

from sim_backend.virtual_lab.camera import CameraModel, VirtualCamera
from tests.vision_tracker.scenes import grid_state
from vision_tracker.errors import SourceOpenError, SourceReadError
from vision_tracker.sources import (
    ImageFolderSource,
    IteratorSource,
    VideoCaptureSource,
    open_source,
)


def small_frames(n):
    camera = VirtualCamera(CameraModel(width_px=320, height_px=240), seed=0)
    return [camera.render(grid_state(3, seed=k), k) for k in range(n)]


def test_image_folder_in_name_order_with_timestamps(tmp_path):
    images = small_frames(3)
    for k, image in enumerate(images):
        cv2.imwrite(str(tmp_path / f"frame_{k:03d}.png"), image)
    (tmp_path / "notes.txt").write_text("not an image")
    with open_source(str(tmp_path), fps=10) as source:
        assert isinstance(source, ImageFolderSource)
        frames = list(source)
    assert [f.t_s for f in frames] == [0.0, 0.1, 0.2]
    assert all(np.array_equal(f.image, i) for f, i in zip(frames, images, strict=True))


def test_video_file_frames_carry_increasing_timestamps(tmp_path):
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(
        str(path), cv2.VideoWriter_fourcc(*"MJPG"), 20.0, (320, 240), isColor=False
    )
    if not writer.isOpened():
        pytest.skip("this OpenCV build cannot write MJPG video")
    for image in small_frames(4):
        writer.write(image)
    writer.release()
    with open_source(str(path)) as source:
        assert isinstance(source, VideoCaptureSource)
        frames = list(source)
    assert len(frames) == 4
    assert frames[0].image.shape == (240, 320) and frames[0].image.dtype == np.uint8
    assert np.allclose(np.diff([f.t_s for f in frames]), 1 / 20, atol=1e-3)


def test_any_iterator_of_frames(tmp_path):
    camera = VirtualCamera(CameraModel(width_px=320, height_px=240), seed=0)
    states = [(k * 0.5, grid_state(2, seed=k)) for k in range(3)]
    colour = np.zeros((240, 320, 3), np.uint8)
    items = [*camera.frames(states), (colour, 9.0)]
    frames = list(open_source(items))
    assert [f.t_s for f in frames] == [0.0, 0.5, 1.0, 9.0]
    assert frames[-1].image.shape == (240, 320)


@pytest.mark.parametrize(
    ("item", "message"),
    [
        ("a string", r"frame 1: expected a Frame"),
        ((np.zeros((4, 4)), 0.0), r"frame 1: the image must be a uint8 numpy array, not float64"),
        ((np.zeros((4, 4), np.uint8), "soon"), r"frame 1: timestamp 'soon' is not a number"),
    ],
)
def test_a_bad_iterator_item_names_its_position(item, message):
    good = (np.zeros((4, 4), np.uint8), 0.0)
    with pytest.raises(SourceReadError, match=message):
        list(IteratorSource([good, item]))


def test_a_camera_that_cannot_be_opened_is_one_clear_error():
    with pytest.raises(SourceOpenError, match="^cannot open camera 57$"):
        open_source("57")
    with pytest.raises(SourceOpenError, match="^cannot open camera /dev/null$"):
        open_source("/dev/null")  # a device node that is no camera


def test_a_missing_file_or_empty_folder_is_one_clear_error(tmp_path):
    with pytest.raises(
        SourceOpenError, match="no such camera, video file or image folder: .*nope.avi"
    ):
        open_source(str(tmp_path / "nope.avi"))
    with pytest.raises(SourceOpenError, match="holds no images"):
        open_source(str(tmp_path))


def test_close_is_idempotent_and_a_closed_source_says_so(tmp_path):
    source = IteratorSource([])
    source.close()
    source.close()
    with pytest.raises(SourceReadError, match="is closed"):
        iter(source)


@pytest.mark.parametrize("fps", [0.0, -1.0, float("nan"), float("inf")])
def test_a_frame_rate_that_cannot_stamp_frames_is_refused(tmp_path, fps):
    """--fps 0 used to become 30 silently, and --fps -1 gave negative times."""
    cv2.imwrite(str(tmp_path / "0.png"), small_frames(1)[0])
    with pytest.raises(SourceOpenError, match="positive number of frames per second"):
        open_source(str(tmp_path), fps=fps)
    with pytest.raises(SourceOpenError, match="positive number of frames per second"):
        ImageFolderSource(tmp_path, fps=fps)

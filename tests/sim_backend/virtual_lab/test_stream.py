"""The virtual camera's MJPEG stream, read back over 127.0.0.1 as a network camera is read."""

import threading
import time
import urllib.error
import urllib.request

import numpy as np
import pytest

from sim_backend.virtual_lab.camera import CameraFrame, CameraModel, Imaging, VirtualCamera
from sim_backend.virtual_lab.stream import CameraStreamError, FramePublisher, MjpegServer
from tests.vision_tracker.scenes import calibrated, grid_state, pose_errors, rms
from vision_tracker.errors import SourceReadError
from vision_tracker.pipeline import TrackingPipeline
from vision_tracker.roster import Roster
from vision_tracker.sources import MjpegStreamSource, open_source

SMALL = CameraModel(width_px=320, height_px=180)


class Lab:
    """A thread publishing frames, as the live lab does while its clock runs."""

    def __init__(self, publisher, frames, period_s=0.0):
        self.publisher = publisher
        self._frames = frames
        self._period_s = period_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        for frame in self._frames:
            if self._stop.is_set():
                return
            self.publisher.publish(frame)
            self._stop.wait(self._period_s)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()


def moving(k):
    """The world at frame k: 30 robots creeping along +x, 0.5 mm per frame."""
    start = grid_state(30, seed=4)
    return start.__class__(start.x_mm + 0.5 * k, start.y_mm, start.theta_rad, start.tag_ids)


def endless(images, t0=0.0, dt=0.01):
    """Frames cycling through a few pre-rendered images, numbered and stamped without end."""
    k = 0
    while True:
        yield CameraFrame(images[k % len(images)], t0 + k * dt, k)
        k += 1


def test_rendered_frames_cross_the_stream_with_their_times_and_the_tracker_finds_the_robots():
    camera = VirtualCamera(seed=1)
    pipeline = TrackingPipeline(calibrated(camera), Roster.from_tags(list(range(30))))
    frames = (CameraFrame(camera.render(moving(k), k), 0.1 * k, k) for k in range(200))
    publisher = FramePublisher()
    server = MjpegServer(publisher)
    with server, Lab(publisher, frames, 0.02), open_source(server.url) as source:
        assert isinstance(source, MjpegStreamSource)
        results = list(pipeline.run(source, max_frames=6))
    indices = [r.frame.index for r in results]
    assert indices == sorted(set(indices))
    for result in results:
        k = result.frame.index
        assert result.frame.t_s == 0.1 * k  # the lab's timestamp, exactly
        assert result.frame.image.shape == (1080, 1920)
        error_mm, _ = pose_errors(result.poses, moving(k))
        assert len(error_mm) == 30
        assert rms(error_mm) < 1.0 and error_mm.max() < 3.0


def test_a_slow_reader_skips_to_the_newest_frame():
    camera = VirtualCamera(imaging=Imaging(noise_sigma=2))
    images = [camera.render(grid_state(5, seed=k), k) for k in range(3)]
    publisher = FramePublisher()
    server = MjpegServer(publisher)
    with server, Lab(publisher, endless(images), 0.002), MjpegStreamSource(server.url) as source:
        frames = iter(source)
        first = next(frames).index
        time.sleep(0.5)  # busy elsewhere while the lab publishes about 200 frames
        newest = publisher.published - 1
        after = [next(frames).index for _ in range(6)]
    assert first < after[0] and after == sorted(set(after))
    # a frame or two may wait in the sockets' buffers; then comes the newest
    assert max(after[:5]) >= newest
    # the frames published while the reader was busy were skipped, but for the few in transit
    # (how many were published depends on the machine's load, so count them)
    assert server.frames_sent <= 1 + 6 + 10
    assert server.frames_dropped >= (newest - first) - 10


def test_several_clients_watch_at_once_and_each_frame_is_encoded_once():
    images = [VirtualCamera(SMALL).render(grid_state(3, seed=k), k) for k in range(3)]
    publisher = FramePublisher()
    server = MjpegServer(publisher, quality=90)
    with (
        server,
        MjpegStreamSource(server.url) as a,
        MjpegStreamSource(server.url) as b,
        Lab(publisher, endless(images), 0.005),
    ):
        seen_a = [f.index for _, f in zip(range(10), a, strict=False)]
        seen_b = [f.index for _, f in zip(range(10), b, strict=False)]
    assert seen_a == sorted(set(seen_a)) and seen_b == sorted(set(seen_b))
    assert server.frames_sent >= 20
    assert server.frames_encoded <= publisher.published


def test_closing_the_server_ends_the_reader_with_an_error_naming_the_url():
    images = [VirtualCamera(SMALL).render(grid_state(2), 0)]
    publisher = FramePublisher()
    server = MjpegServer(publisher)
    with Lab(publisher, endless(images), 0.01), MjpegStreamSource(server.url) as source:
        frames = iter(source)
        next(frames)
        server.close()
        server.close()  # harmless twice
        with pytest.raises(SourceReadError, match=f"^stream {server.url} ended after"):
            for _ in range(1000):
                next(frames)


def test_an_iterable_of_frames_is_served_until_it_ends():
    camera = VirtualCamera(SMALL)
    states = [(0.5 * k, grid_state(2, seed=k)) for k in range(3)]
    with MjpegServer(camera.frames(states)) as server:
        with pytest.raises(SourceReadError, match="ended after"):
            list(MjpegStreamSource(server.url))
        assert server.publisher.closed and server.publisher.published == 3


def test_the_publisher_hands_each_reader_the_newest_frame_and_counts_what_it_skipped():
    publisher = FramePublisher()
    image = np.zeros((4, 4), np.uint8)
    assert publisher.latest() is None
    publisher.publish(CameraFrame(image, 0.0, 0))
    cursor = publisher.frames()  # starts at the newest frame already published
    for k in range(1, 5):
        publisher.publish(CameraFrame(image, 0.1 * k, k))
    assert cursor.next_frame().index == 4 and cursor.dropped == 4
    assert cursor.next_frame(timeout=0.01) is None  # nothing newer yet
    publisher.publish(CameraFrame(image, 0.5, 5))
    publisher.close()
    publisher.publish(CameraFrame(image, 0.6, 6))  # ignored once closed
    assert [f.index for f in cursor] == [5]
    assert (cursor.delivered, cursor.dropped, publisher.published) == (2, 4, 6)


def test_only_the_stream_path_is_served():
    with MjpegServer(FramePublisher()) as server:
        assert server.url == f"http://127.0.0.1:{server.port}/stream.mjpg"
        with pytest.raises(urllib.error.HTTPError, match="404"):
            urllib.request.urlopen(server.url.replace("stream.mjpg", "other"), timeout=5)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"host": "0.0.0.0"}, r"serves this machine only \(127.0.0.1\), not '0.0.0.0'"),
        ({"host": "camera.example"}, r"not 'camera.example'"),
        ({"quality": 0}, r"JPEG quality must be 1 to 100, not 0"),
    ],
)
def test_bad_server_options_are_one_clear_error(options, message):
    with pytest.raises(CameraStreamError, match=message):
        MjpegServer(FramePublisher(), **options)


def test_a_port_in_use_is_one_clear_error():
    with MjpegServer(FramePublisher()) as server:
        taken = server.port
        with pytest.raises(CameraStreamError, match=f"127.0.0.1:{taken}: "):
            MjpegServer(FramePublisher(), port=taken)

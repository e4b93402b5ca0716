"""The MJPEG stream reader against plain network cameras: what they send, and how they fail.

Each camera here is a real HTTP server on 127.0.0.1 writing its stream the way cameras do
(with or without Content-Length and timestamps, with either boundary spelling).
"""

import functools
import http.server
import socket
import struct
import threading

import cv2
import numpy as np
import pytest

from sim_backend.virtual_lab.camera import CameraModel, VirtualCamera
from tests.vision_tracker.scenes import grid_state
from vision_tracker.errors import NotMjpegError, SourceOpenError, SourceReadError
from vision_tracker.sources import MjpegStreamSource, VideoCaptureSource, open_source


def jpegs(n):
    camera = VirtualCamera(CameraModel(width_px=320, height_px=240), seed=0)
    return [
        cv2.imencode(".jpg", camera.render(grid_state(3, seed=k), k))[1].tobytes() for k in range(n)
    ]


class Camera(http.server.BaseHTTPRequestHandler):
    """A network camera's HTTP side; the class attributes say how it writes its stream."""

    frames: list[bytes] = []
    boundary = "myboundary"  # as announced in the Content-Type
    delimiter = "--myboundary"  # as written before each part
    headers_of = staticmethod(lambda k, data: {"Content-Length": len(data)})
    content_type = "multipart/x-mixed-replace; boundary={boundary}"
    then = "end"  # after the frames: "end" (the closing delimiter), "reset" or "stall"

    def do_GET(self):
        self.send_response(200)
        self.send_header("Content-Type", self.content_type.format(boundary=self.boundary))
        self.end_headers()
        for k, data in enumerate(self.frames):
            head = "".join(
                f"{name}: {value}\r\n" for name, value in self.headers_of(k, data).items()
            )
            self.wfile.write(
                f"{self.delimiter}\r\nContent-Type: image/jpeg\r\n{head}\r\n".encode()
                + data
                + b"\r\n"
            )
        if self.then == "reset":  # half a frame, then a TCP reset
            self.wfile.write(f"{self.delimiter}\r\nContent-Length: 5000\r\n\r\n".encode())
            self.wfile.write(self.frames[0][:2500])
            self.connection.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
            self.connection.close()
        elif self.then == "stall":
            self.stalled.wait(10)
        else:
            self.wfile.write(f"{self.delimiter}--\r\n".encode())

    def log_message(self, *args):
        pass


@pytest.fixture
def camera():
    """Start a camera with the given behaviour; yields a function giving its URL."""
    servers = []

    def start(handler=Camera, **behaviour):
        if "headers_of" in behaviour:
            behaviour["headers_of"] = staticmethod(behaviour["headers_of"])
        kind = type("ThisCamera", (handler,), {**behaviour, "stalled": threading.Event()})
        server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), kind)
        server.daemon_threads = True
        threading.Thread(target=server.serve_forever, args=(0.05,), daemon=True).start()
        servers.append((server, kind))
        return f"http://127.0.0.1:{server.server_address[1]}/video"

    yield start
    for server, kind in servers:
        kind.stalled.set()
        server.shutdown()
        server.server_close()


def read_all(url, **options):
    """Every frame until the stream ends, and the error it ended with."""
    frames = []
    with pytest.raises(SourceReadError) as ended, MjpegStreamSource(url, **options) as source:
        frames.extend(source)
    return frames, str(ended.value)


def test_a_camera_without_timestamps_is_stamped_by_arrival_from_the_first_frame(camera):
    data = jpegs(4)
    url = camera(frames=data)
    frames, ended = read_all(url)
    assert ended == f"stream {url} ended after 4 frames"
    assert [f.index for f in frames] == [0, 1, 2, 3]
    times = [f.t_s for f in frames]
    assert times[0] == 0.0 and times == sorted(times)
    for frame, jpeg in zip(frames, data, strict=True):
        assert np.array_equal(frame.image, cv2.imdecode(np.frombuffer(jpeg, np.uint8), 0))


@pytest.mark.parametrize(
    ("boundary", "delimiter", "with_length"),
    [
        ('"myboundary"', "--myboundary", True),  # quoted
        ("--myboundary", "--myboundary", True),  # announced with its dashes, as some do
        ("myboundary", "--myboundary", False),  # no Content-Length: parts end at the boundary
    ],
)
def test_the_ways_cameras_write_parts(camera, boundary, delimiter, with_length):
    data = jpegs(3)

    def headers_of(k, jpeg):
        stamp = {"X-Timestamp": f"{10 + k / 4}", "X-Frame-Index": 7 + k}
        return {"Content-Length": len(jpeg), **stamp} if with_length else stamp

    url = camera(frames=data, boundary=boundary, delimiter=delimiter, headers_of=headers_of)
    frames, _ = read_all(url)
    assert [(f.index, f.t_s) for f in frames] == [(7, 10.0), (8, 10.25), (9, 10.5)]
    for frame, jpeg in zip(frames, data, strict=True):
        assert np.array_equal(frame.image, cv2.imdecode(np.frombuffer(jpeg, np.uint8), 0))


def test_a_refused_connection_is_a_clear_open_error():
    with socket.socket() as probe:  # a port nobody listens on
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    url = f"http://127.0.0.1:{port}/stream.mjpg"
    with pytest.raises(SourceOpenError, match=f"^cannot open stream {url}: Connection refused$"):
        MjpegStreamSource(url)
    with pytest.raises(SourceOpenError, match="Connection refused"):
        open_source(url)


def test_a_reset_a_stall_and_a_broken_part_are_read_errors_naming_the_url(camera):
    url = camera(frames=jpegs(2), then="reset")
    frames, ended = read_all(url)
    assert len(frames) == 2
    assert ended in (
        f"stream {url} broke: Connection reset by peer",
        f"stream {url} broke off in the middle of frame 2",
    )
    url = camera(frames=jpegs(1), then="stall")
    frames, ended = read_all(url, timeout_s=0.3)
    assert len(frames) == 1 and ended == f"stream {url} sent nothing for 0.3 s"
    url = camera(frames=[b"not a jpeg"])
    assert read_all(url)[1] == f"stream {url}: frame 0 is not a JPEG image"
    url = camera(
        frames=jpegs(1), headers_of=lambda k, d: {"Content-Length": len(d), "X-Timestamp": "soon"}
    )
    assert "frame 0 has a malformed X-Timestamp or X-Frame-Index ('soon'" in read_all(url)[1]


def test_an_answer_that_is_no_mjpeg_stream(camera):
    url = camera(frames=[], content_type="text/html")
    with pytest.raises(
        NotMjpegError, match=f"^{url} is not an MJPEG stream \\(Content-Type: text/html\\)$"
    ):
        MjpegStreamSource(url)

    class Missing(http.server.BaseHTTPRequestHandler):
        def do_GET(self):
            self.send_error(404)

        def log_message(self, *args):
            pass

    url = camera(Missing)
    with pytest.raises(
        SourceOpenError, match=f"^cannot open stream {url}: it answered 404 Not Found$"
    ):
        open_source(url)


def test_open_source_sends_other_http_video_to_opencv(tmp_path, camera):
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(
        str(path), cv2.VideoWriter_fourcc(*"MJPG"), 20.0, (320, 240), isColor=False
    )
    if not writer.isOpened():
        pytest.skip("this OpenCV build cannot write MJPG video")
    for k in range(4):
        writer.write(np.full((240, 320), 50 * k, np.uint8))
    writer.release()
    files = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(tmp_path))
    files.log_message = lambda *args: None
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), files)
    threading.Thread(target=server.serve_forever, args=(0.05,), daemon=True).start()
    try:
        with open_source(f"http://127.0.0.1:{server.server_address[1]}/clip.avi") as source:
            assert isinstance(source, VideoCaptureSource)
            assert len(list(source)) == 4
    finally:
        server.shutdown()
        server.server_close()

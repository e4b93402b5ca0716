"""The virtual camera as a network camera: its newest frame, served as an HTTP MJPEG stream.

``FramePublisher`` holds the newest ``CameraFrame``: the lab's thread calls ``publish`` as
its clock advances, and readers (in-process ``frames()`` iterators, the server's clients)
wait for a newer one, skipping any they were too slow to take. ``MjpegServer`` serves it on
127.0.0.1 at ``/stream.mjpg`` (and ``/``) as ``multipart/x-mixed-replace``; every part
carries ``Content-Type: image/jpeg``, ``Content-Length``, ``X-Timestamp`` (lab seconds)
and ``X-Frame-Index``. Each frame is encoded once (grey, or colour at full chroma
resolution), however many clients watch.
"""

from __future__ import annotations

import contextlib
import ipaddress
import socket
import threading
from collections.abc import Iterable
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import cv2

from sim_backend.errors import VirtualLabError
from sim_backend.virtual_lab.camera import CameraFrame

DEFAULT_QUALITY = 80  # JPEG quality: tags track as well as from the raw frame (spec bounds)
BOUNDARY = "kilostation-frame"
STREAM_PATHS = ("/stream.mjpg", "/")
POLL_S = 0.05  # how often the server and a waiting client check whether it is closing
SEND_BUFFER_BYTES = 64 * 1024  # a slow client's kernel backlog stays about one frame
CLOSE_WAIT_S = 5.0  # longest close() waits for the clients' streams and the threads to end


def jpeg_options(quality: int) -> list[int]:
    """cv2.imencode's options: the quality, and colour kept at full resolution (4:4:4): an
    LED is a few pixels wide, and halved chroma would smear it into its surroundings."""
    return [
        cv2.IMWRITE_JPEG_QUALITY,
        quality,
        cv2.IMWRITE_JPEG_SAMPLING_FACTOR,
        cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444,
    ]


class CameraStreamError(VirtualLabError):
    """The camera stream cannot be served: a bad option, or the address cannot be bound."""


class FramePublisher:
    """The newest camera frame, shared by one writer and any number of readers (thread-safe).

    Frames are numbered 1, 2, ... as published. Nothing is queued: a reader that falls
    behind gets the newest frame and counts the ones it skipped.
    """

    def __init__(self) -> None:
        self._changed = threading.Condition()
        self._frame: CameraFrame | None = None
        self._count = 0
        self._closed = False

    @property
    def published(self) -> int:
        """How many frames have been published."""
        return self._count

    @property
    def closed(self) -> bool:
        """Whether ``close()`` was called (readers end once they have the last frame)."""
        return self._closed

    def publish(self, frame: CameraFrame) -> None:
        """Make ``frame`` the newest and wake the readers; ignored once closed."""
        with self._changed:
            if self._closed:
                return
            self._frame = frame
            self._count += 1
            self._changed.notify_all()

    def latest(self) -> CameraFrame | None:
        """The newest frame, without waiting (None before the first)."""
        return self._frame

    def wait_newer(
        self, after: int, timeout: float | None = None
    ) -> tuple[int, CameraFrame] | None:
        """The newest frame and its number once one newer than number ``after`` exists.

        None when the publisher is closed with nothing newer, or after ``timeout`` seconds.
        """
        with self._changed:
            self._changed.wait_for(lambda: self._count > after or self._closed, timeout)
            if self._count > after and self._frame is not None:
                return self._count, self._frame
            return None

    def frames(self) -> FrameCursor:
        """An iterator over the frames from now on, newest first, ending when closed."""
        return FrameCursor(self)

    def close(self) -> None:
        """Publish no more: readers end after the last frame. Harmless twice."""
        with self._changed:
            self._closed = True
            self._changed.notify_all()


class FrameCursor:
    """One reader's place in a publisher: each frame is newer than the last one it gave.

    It starts at the newest frame published (if any). ``delivered`` counts the frames it
    gave, ``dropped`` the ones published in between that it skipped.
    """

    def __init__(self, publisher: FramePublisher) -> None:
        self._publisher = publisher
        self.number = max(publisher.published - 1, 0)  # the last frame given, as numbered
        self.delivered = 0
        self.dropped = 0

    def next_frame(self, timeout: float | None = None) -> CameraFrame | None:
        """The next (newest) frame; None if the publisher closed or ``timeout`` s passed."""
        got = self._publisher.wait_newer(self.number, timeout)
        if got is None:
            return None
        number, frame = got
        self.dropped += number - self.number - 1
        self.delivered += 1
        self.number = number
        return frame

    def __iter__(self) -> FrameCursor:
        return self

    def __next__(self) -> CameraFrame:
        frame = self.next_frame()
        if frame is None:
            raise StopIteration
        return frame


class MjpegServer:
    """Serves a publisher's frames (or an iterable's, pumped by a thread) as an MJPEG stream.

    ``url`` is where a reader connects. Serving runs on background threads from the
    start; ``close()`` ends every client's stream and stops them. Counters for tests:
    ``frames_sent`` and ``frames_dropped`` (over all clients), ``frames_encoded``.
    """

    def __init__(
        self,
        frames: FramePublisher | Iterable[CameraFrame],
        host: str = "127.0.0.1",
        port: int = 0,
        quality: int = DEFAULT_QUALITY,
    ) -> None:
        if not 1 <= int(quality) <= 100:
            raise CameraStreamError(f"JPEG quality must be 1 to 100, not {quality}")
        address = _loopback(host)
        self.quality = int(quality)
        self._owns_publisher = not isinstance(frames, FramePublisher)
        self.publisher = FramePublisher() if self._owns_publisher else frames
        self.frames_sent = self.frames_dropped = self.frames_encoded = 0
        self._lock = threading.Lock()
        self._jpeg: tuple[int, CameraFrame, bytes] | None = None  # the newest encoding
        self._jpeg_lock = threading.Lock()
        self._connections: set[socket.socket] = set()
        self._gone = threading.Condition(self._lock)  # a client's stream ended
        self._closing = threading.Event()
        try:
            self._httpd = _HttpServer((address, int(port)), _StreamHandler)
        except OSError as error:
            raise CameraStreamError(
                f"cannot serve the camera stream on {address}:{port}: {error.strerror}"
            ) from None
        self._httpd.stream = self
        self.port = int(self._httpd.server_address[1])
        serve = threading.Thread(target=self._httpd.serve_forever, args=(POLL_S,), daemon=True)
        self._threads = [serve]
        if self._owns_publisher:
            self._threads.append(threading.Thread(target=self._pump, args=(frames,), daemon=True))
        for thread in self._threads:
            thread.start()

    @property
    def url(self) -> str:
        """The stream's address, ``http://127.0.0.1:PORT/stream.mjpg``."""
        return f"http://{self._httpd.server_address[0]}:{self.port}{STREAM_PATHS[0]}"

    def close(self) -> None:
        """End every client's stream, stop serving and join the threads. Harmless twice.

        A publisher given by the caller stays open (the lab closes it); the server's own
        (for an iterable) is closed.
        """
        if self._closing.is_set():
            return
        self._closing.set()
        self._httpd.shutdown()
        self._httpd.server_close()
        with self._lock:
            for connection in self._connections:  # wakes a handler blocked on a slow client
                with contextlib.suppress(OSError):
                    connection.shutdown(socket.SHUT_RDWR)
            self._gone.wait_for(lambda: not self._connections, CLOSE_WAIT_S)
        if self._owns_publisher:
            self.publisher.close()
        for thread in self._threads:
            thread.join(CLOSE_WAIT_S)

    def __enter__(self) -> MjpegServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---- serving (on the handlers' threads) ---------------------------------------------
    def _encoded(self, number: int, frame: CameraFrame) -> tuple[CameraFrame, bytes]:
        """Frame ``number`` and its JPEG, or a newer frame's if that is encoded already.

        The newest encoding is kept, so each frame is encoded once for all clients.
        """
        with self._jpeg_lock:
            if self._jpeg is None or self._jpeg[0] < number:
                ok, data = cv2.imencode(".jpg", frame.image, jpeg_options(self.quality))
                if not ok:
                    raise CameraStreamError(f"cannot encode frame {frame.index} as JPEG")
                self._jpeg = (number, frame, data.tobytes())
                self.frames_encoded += 1
            _, frame, data = self._jpeg
            return frame, data

    def serve_client(self, handler: _StreamHandler) -> None:
        """Send the newest frame each time one is published, until either side stops."""
        connection = handler.connection
        connection.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER_BYTES)
        with self._lock:
            self._connections.add(connection)
        cursor = self.publisher.frames()
        try:
            handler.send_response(200)
            handler.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={BOUNDARY}")
            handler.send_header("Cache-Control", "no-cache, no-store")
            handler.send_header("Connection", "close")
            handler.end_headers()
            while not self._closing.is_set():
                before = cursor.dropped
                frame = cursor.next_frame(POLL_S)
                if frame is None:
                    if self.publisher.closed:
                        break
                    continue
                handler.wfile.write(self._part(cursor.number, frame))
                with self._lock:
                    self.frames_sent += 1
                    self.frames_dropped += cursor.dropped - before
            handler.wfile.write(f"--{BOUNDARY}--\r\n".encode())
        except OSError:
            pass  # the client left, or close() cut it off
        finally:
            with self._lock:
                self._connections.discard(connection)
                self._gone.notify_all()

    def _part(self, number: int, frame: CameraFrame) -> bytes:
        """One multipart part: the boundary, the headers and the JPEG."""
        frame, data = self._encoded(number, frame)
        head = (
            f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(data)}\r\n"
            f"X-Timestamp: {float(frame.t_s)!r}\r\nX-Frame-Index: {int(frame.index)}\r\n\r\n"
        )
        return head.encode() + data + b"\r\n"

    def _pump(self, frames: Iterable[CameraFrame]) -> None:
        """Publish an iterable's frames as fast as it yields them; close at its end."""
        try:
            for frame in frames:
                if self._closing.is_set():
                    break
                self.publisher.publish(frame)
        finally:
            self.publisher.close()


class _HttpServer(ThreadingHTTPServer):
    """The HTTP side: a thread per client, each holding the way back to its MjpegServer."""

    daemon_threads = True
    stream: MjpegServer


class _StreamHandler(BaseHTTPRequestHandler):
    """GET /stream.mjpg or / gives the stream; anything else is 404."""

    server_version = "kilostation-camera/1"

    def do_GET(self) -> None:  # noqa: N802 (the name http.server calls)
        if self.path.split("?", 1)[0] not in STREAM_PATHS:
            self.send_error(404, "the camera stream is at /stream.mjpg")
            return
        self.server.stream.serve_client(self)

    def log_message(self, format: str, *args: object) -> None:  # noqa: A002
        """Quiet: a lab serving its camera prints nothing per request."""


def _loopback(host: str) -> str:
    """The loopback address to bind for ``host``; anything reachable from outside is refused."""
    address = "127.0.0.1" if host == "localhost" else host
    try:
        ip = ipaddress.ip_address(address)
        ok = ip.version == 4 and ip.is_loopback
    except ValueError:
        ok = False
    if not ok:
        raise CameraStreamError(
            f"the camera stream serves this machine only (127.0.0.1), not {host!r}"
        )
    return address

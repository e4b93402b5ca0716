"""Frame sources behind one interface: camera devices, stream URLs, video files, image folders, iterators.

Every source is an iterable of ``Frame`` objects with timestamps in seconds, a context
manager, and has an idempotent ``close()``. ``open_source`` picks the kind from what a user
types: ``0`` (a device index), a stream URL, a video file or an image folder. An
``http://`` or ``https://`` URL is asked for first: if it answers with a
``multipart/x-mixed-replace`` stream (an MJPEG network camera, the virtual lab's camera)
``MjpegStreamSource`` reads it, keeping each part's headers; any other answer goes to
OpenCV. Other URLs (``rtsp://...``) go to OpenCV directly.
"""

from __future__ import annotations

import abc
import contextlib
import http.client
import math
import socket
import time
import urllib.parse
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from vision_tracker.errors import NotMjpegError, SourceOpenError, SourceReadError
from vision_tracker.frames import Frame, as_frame, colour_of, to_gray

DEFAULT_FPS = 30.0
IMAGE_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".webp"})
MJPEG_TYPE = "multipart/x-mixed-replace"
MAX_HEADER_LINE = 8192  # bytes; a longer line between frames means this is no MJPEG stream
MAX_GAP_BYTES = 1 << 20  # most bytes skipped looking for a part boundary
RECEIVE_BUFFER_BYTES = 64 * 1024  # kernel backlog of a slow reader: a frame or two, not seconds


class FrameSource(abc.ABC):
    """Base of all frame sources: iteration yields frames; ``close()`` may be called twice."""

    description = "frame source"

    def __init__(self) -> None:
        self._closed = False

    def __iter__(self) -> Iterator[Frame]:
        if self._closed:
            raise SourceReadError(f"{self.description} is closed")
        return self._frames()

    @abc.abstractmethod
    def _frames(self) -> Iterator[Frame]:
        """The frames of this source, in order (each source says how it reads them)."""

    def close(self) -> None:
        """Release the device or file; harmless when already closed."""
        if not self._closed:
            self._closed = True
            self._release()

    def _release(self) -> None:  # noqa: B027 (an optional hook, not abstract)
        """Free what the source holds (nothing by default)."""

    def __enter__(self) -> FrameSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class IteratorSource(FrameSource):
    """Any iterable of items following the frame contract of ``vision_tracker.frames``."""

    def __init__(self, items: Iterable[Any], description: str = "frame iterator") -> None:
        super().__init__()
        self._items = items
        self.description = description

    def _frames(self) -> Iterator[Frame]:
        for index, item in enumerate(self._items):
            yield as_frame(item, index)


class ImageFolderSource(FrameSource):
    """The images of a folder in name order, timestamped ``index / fps`` seconds."""

    def __init__(self, folder: str | Path, fps: float = DEFAULT_FPS) -> None:
        super().__init__()
        self.folder = Path(folder)
        self.fps = _check_fps(fps)
        self.description = f"image folder {self.folder}"
        if not self.folder.is_dir():
            raise SourceOpenError(f"no such image folder: {self.folder}")
        self.paths = sorted(p for p in self.folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.paths:
            raise SourceOpenError(f"image folder {self.folder} holds no images")

    def _frames(self) -> Iterator[Frame]:
        for index, path in enumerate(self.paths):
            image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
            if image is None:
                raise SourceReadError(f"cannot read image {path}")
            yield Frame(image, index / self.fps, index)


class ImageFileSource(FrameSource):
    """A single image file as a one-frame source at t = 0 s."""

    def __init__(self, path: str | Path) -> None:
        super().__init__()
        self.path = Path(path)
        self.description = f"image {self.path}"
        if not self.path.is_file():
            raise SourceOpenError(f"no such image: {self.path}")

    def _frames(self) -> Iterator[Frame]:
        image = cv2.imread(str(self.path), cv2.IMREAD_GRAYSCALE)
        if image is None:
            raise SourceReadError(f"cannot read image {self.path}")
        yield Frame(image, 0.0, 0)


class VideoCaptureSource(FrameSource):
    """A camera device, a stream URL or a video file read through cv2.VideoCapture.

    Devices and streams are stamped with the monotonic clock (s since the first frame);
    files with the container's position, falling back to ``index / fps``.
    """

    def __init__(self, target: int | str, fps: float | None = None) -> None:
        super().__init__()
        self.target = target
        self.is_file = isinstance(target, str) and Path(target).is_file()
        self.is_device = isinstance(target, int) or (
            isinstance(target, str) and Path(target).exists() and not self.is_file
        )
        kind = "camera" if self.is_device else "video file" if self.is_file else "stream"
        self.description = f"{kind} {target}"
        with _quiet_opencv():
            self._capture = cv2.VideoCapture(target)
            opened = self._capture.isOpened()
        if not opened:
            self._capture.release()
            raise SourceOpenError(f"cannot open {self.description}")
        reported = self._capture.get(cv2.CAP_PROP_FPS)
        known = reported if math.isfinite(reported) and reported > 0 else DEFAULT_FPS
        self.fps = known if fps is None else _check_fps(fps)

    def _frames(self) -> Iterator[Frame]:
        start = None
        index = 0
        while not self._closed:
            ok, image = self._capture.read()
            if not ok:
                if self.is_file or (index > 0 and not self.is_device):
                    return  # the end of a file or of a stream
                raise SourceReadError(
                    f"{self.description} stopped delivering frames after {index} frames"
                )
            if self.is_file:
                position = self._capture.get(cv2.CAP_PROP_POS_MSEC) / 1000.0
                t_s = position if index == 0 or position > 0 else index / self.fps
            else:
                now = time.monotonic()
                start = now if start is None else start
                t_s = now - start
            image = np.ascontiguousarray(image)
            yield Frame(to_gray(image), t_s, index, colour_of(image))
            index += 1

    def _release(self) -> None:  # noqa: B027 (an optional hook, not abstract)
        self._capture.release()


class MjpegStreamSource(FrameSource):
    """A multipart MJPEG stream over HTTP: a network camera, or the virtual lab's camera.

    Each part's JPEG is decoded as grey. A part's ``X-Timestamp`` header (seconds) is the
    frame's ``t_s`` and ``X-Frame-Index`` its index; without them, the arrival time
    (monotonic seconds since the first frame) and the count of frames read. A stream that
    ends, breaks or sends nothing for ``timeout_s`` is a ``SourceReadError``; one that
    cannot be reached a ``SourceOpenError``, both naming the URL. ``fps`` is the stream's
    nominal rate, kept as ``self.fps`` (None when not given; the stream does not say).
    """

    def __init__(self, url: str, fps: float | None = None, timeout_s: float = 10.0) -> None:
        super().__init__()
        self.url = url
        self.description = f"stream {url}"
        self.fps = None if fps is None else _check_fps(fps)
        self.timeout_s = float(timeout_s)
        self._start: float | None = None
        self._received = 0
        self._pending: str | None = None  # a delimiter ("part", "end") read with a body
        self._connection, self._socket, self._response = self._connect()
        try:
            self._delimiters = self._check_response()
        except SourceOpenError:
            self._release()
            raise

    def _connect(
        self,
    ) -> tuple[http.client.HTTPConnection, socket.socket, http.client.HTTPResponse]:
        """Connect and send the GET; the connection, its socket and the response head."""
        parts = urllib.parse.urlsplit(self.url)
        if parts.scheme not in ("http", "https") or not parts.hostname:
            raise SourceOpenError(f"not an http(s) stream URL: {self.url}")
        kind = (
            http.client.HTTPSConnection if parts.scheme == "https" else http.client.HTTPConnection
        )
        connection = kind(parts.hostname, parts.port, timeout=self.timeout_s)
        target = (parts.path or "/") + (f"?{parts.query}" if parts.query else "")
        try:
            connection.connect()
            sock = connection.sock
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)
            connection.request("GET", target, headers={"Accept": f"{MJPEG_TYPE}, */*"})
            response = connection.getresponse()
        except (OSError, http.client.HTTPException) as error:
            connection.close()
            raise SourceOpenError(f"cannot open stream {self.url}: {_reason(error)}") from None
        return connection, sock, response

    def _check_response(self) -> tuple[bytes, ...]:
        """The part delimiter lines the response announces; a non-MJPEG answer is an error."""
        response = self._response
        if response.status != 200:
            raise SourceOpenError(
                f"cannot open stream {self.url}: it answered {response.status} {response.reason}"
            )
        content_type = response.getheader("Content-Type", "")
        kind, _, params = content_type.partition(";")
        if kind.strip().lower() != MJPEG_TYPE:
            raise NotMjpegError(
                f"{self.url} is not an MJPEG stream (Content-Type: {content_type or 'none'})"
            )
        boundary = ""
        for param in params.split(";"):
            name, _, value = param.partition("=")
            if name.strip().lower() == "boundary":
                boundary = value.strip().strip('"')
        if not boundary:
            raise NotMjpegError(f"{self.url} names no part boundary ({content_type})")
        # some cameras announce the boundary with its leading dashes, some without
        return tuple({b"--" + boundary.encode(), boundary.encode()})

    def _frames(self) -> Iterator[Frame]:
        while not self._closed:
            try:
                part = self._next_part()
            except TimeoutError:
                if self._closed:
                    return
                raise SourceReadError(
                    f"stream {self.url} sent nothing for {self.timeout_s:g} s"
                ) from None
            except (OSError, http.client.HTTPException) as error:
                if self._closed:
                    return
                raise SourceReadError(f"stream {self.url} broke: {_reason(error)}") from None
            if part is None:
                if self._closed:
                    return
                raise SourceReadError(f"stream {self.url} ended after {self._received} frames")
            yield self._frame(*part)

    def _frame(self, headers: dict[str, str], data: bytes) -> Frame:
        """Decode one part into a frame, stamped by its headers or its arrival."""
        arrival = time.monotonic()
        count = self._received
        # decoded once: grey JPEGs come out grey, colour ones in colour with their grey beside
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise SourceReadError(f"stream {self.url}: frame {count} is not a JPEG image")
        try:
            stamp = headers.get("x-timestamp")
            index = int(headers.get("x-frame-index", count))
            if stamp is None:
                self._start = arrival if self._start is None else self._start
                t_s = arrival - self._start
            else:
                t_s = float(stamp)
        except ValueError:
            raise SourceReadError(
                f"stream {self.url}: frame {count} has a malformed X-Timestamp or "
                f"X-Frame-Index ({headers.get('x-timestamp')!r}, {headers.get('x-frame-index')!r})"
            ) from None
        self._received += 1
        return Frame(to_gray(image), t_s, index, colour_of(image))

    def _next_part(self) -> tuple[dict[str, str], bytes] | None:
        """The next part's headers (lower-case names) and body; None at the stream's end."""
        if not self._skip_to_delimiter():
            return None
        headers: dict[str, str] = {}
        while line := self._line():
            if not line.strip():
                break
            name, _, value = line.decode("latin-1").partition(":")
            headers[name.strip().lower()] = value.strip()
        else:
            return None
        length = headers.get("content-length")
        if length is None:
            return headers, self._body_to_delimiter()
        if not length.isdigit():
            raise SourceReadError(f"stream {self.url}: a part has Content-Length {length!r}")
        data = self._response.read(int(length))
        if len(data) < int(length) and not self._closed:
            raise SourceReadError(
                f"stream {self.url} broke off in the middle of frame {self._received}"
            )
        return headers, data

    def _skip_to_delimiter(self) -> bool:
        """Read up to and including the next part delimiter; False at the stream's end."""
        pending, self._pending = self._pending, None
        if pending is not None:
            return pending == "part"
        skipped = 0
        while line := self._line():
            kind = self._delimiter(line)
            if kind is not None:
                return kind == "part"
            skipped += len(line)
            if skipped > MAX_GAP_BYTES:
                raise SourceReadError(f"stream {self.url}: no part boundary in {skipped} bytes")
        return False

    def _body_to_delimiter(self) -> bytes:
        """A part without Content-Length: every line up to the next delimiter (consumed)."""
        lines = []
        while line := self._response.readline():
            self._pending = self._delimiter(line)
            if self._pending is not None:
                break
            lines.append(line)
        body = b"".join(lines)
        return body[:-2] if body.endswith(b"\r\n") else body

    def _delimiter(self, line: bytes) -> str | None:
        """Whether a line starts a part ("part"), ends the stream ("end"), or neither (None)."""
        text = line.strip()
        if text in self._delimiters:
            return "part"
        if text.endswith(b"--") and text[:-2] in self._delimiters:
            return "end"
        return None

    def _line(self) -> bytes:
        """One line of the stream, at most MAX_HEADER_LINE bytes (b"" at its end)."""
        return self._response.readline(MAX_HEADER_LINE)

    def _release(self) -> None:
        with contextlib.suppress(OSError):  # wakes a read blocked in another thread
            self._socket.shutdown(socket.SHUT_RDWR)
        self._response.close()
        self._connection.close()


def _reason(error: BaseException) -> str:
    """What went wrong, in a few words (an OSError's strerror, else its text or class)."""
    if isinstance(error, OSError) and error.strerror:
        return error.strerror
    return str(error) or type(error).__name__


def open_source(spec: str | int | Iterable[Any], fps: float | None = None) -> FrameSource:
    """The frame source a user means: device index or node, URL, video, image, folder, iterable.

    ``fps`` (frames per second, > 0) stamps image folders and files that carry no rate.
    """
    if fps is not None:
        _check_fps(fps)
    if isinstance(spec, int):
        return VideoCaptureSource(spec, fps)
    if not isinstance(spec, str):
        return IteratorSource(spec)
    text = spec.strip()
    if text.isdigit():
        return VideoCaptureSource(int(text), fps)
    if text.lower().startswith(("http://", "https://")):
        try:
            return MjpegStreamSource(text, fps)
        except NotMjpegError:
            return VideoCaptureSource(text, fps)
    if "://" in text:
        return VideoCaptureSource(text, fps)
    path = Path(text)
    if path.is_dir():
        return ImageFolderSource(path, DEFAULT_FPS if fps is None else fps)
    if path.is_file():
        if path.suffix.lower() in IMAGE_SUFFIXES:
            return ImageFileSource(path)
        return VideoCaptureSource(str(path), fps)
    if path.exists():  # a device node such as /dev/video0
        return VideoCaptureSource(str(path), fps)
    raise SourceOpenError(f"no such camera, video file or image folder: {text}")


def _check_fps(fps: float) -> float:
    """A frame rate (frames per second) that can stamp frames: finite and above 0."""
    value = float(fps)
    if not (math.isfinite(value) and value > 0):
        raise SourceOpenError(
            f"a frame rate must be a positive number of frames per second, not {fps}"
        )
    return value


@contextlib.contextmanager
def _quiet_opencv() -> Iterator[None]:
    """Silence OpenCV's own warnings while probing a device, so the user sees one clear error."""
    logging = getattr(getattr(cv2, "utils", None), "logging", None)
    if logging is None:
        yield
        return
    previous = logging.getLogLevel()
    logging.setLogLevel(logging.LOG_LEVEL_SILENT)
    try:
        yield
    finally:
        logging.setLogLevel(previous)

"""What a tab draws of the camera: the frame as a JPEG and the tracked robots in its pixels.

``ViewMaker.make(view)`` scales the backend's latest frame to at most ``max_width`` px,
encodes it as JPEG and lists beside it, per robot: uid, where it is in the image, a point
``HEADING_MM`` ahead of it (its heading), its trail over the last ``trail_s`` lab seconds,
the tracker's state, and the program's state and LED colour where the backend knows them.
It is one binary websocket message: a 4-byte big-endian length, that many bytes of JSON,
then the JPEG. ``ViewPump`` polls the backend at ``fps`` wall frames per second in a thread
and hands each new view to the session, while a tab is listening.
"""

from __future__ import annotations

import json
import struct
import threading
import time

import cv2
import numpy as np

from station.backend import BackendError, CameraView, Observation
from vision_tracker.tracker import STATE_NAMES

VIEW_FPS = 10.0  # wall frames per second sent to the tabs (the issue asks for 5 or more)
MAX_VIEW_WIDTH = 960  # px: a 1920-px frame is halved (a quarter of the bytes to send)
JPEG_QUALITY = 70
HEADING_MM = 45.0  # the heading mark's length, a little more than a Kilobot's diameter
TRAIL_S = 10.0  # lab seconds of trail
TRAIL_POINTS = 48  # samples kept per robot for the trail


def led_colour(code: int) -> str:
    """kilolib's RGB code (r | g << 2 | b << 4, each 0..3) as a CSS colour."""
    channels = [(code >> shift) & 3 for shift in (0, 2, 4)]
    return "#" + "".join(f"{round(c * 255 / 3):02x}" for c in channels)


class ViewMaker:
    """Frames and poses -> view messages, keeping each robot's recent pixels for its trail."""

    def __init__(
        self,
        max_width: int = MAX_VIEW_WIDTH,
        trail_s: float = TRAIL_S,
        trail_points: int = TRAIL_POINTS,
    ) -> None:
        self.max_width = max_width
        self.trail_s = trail_s
        self._uids = np.zeros(0, dtype=np.int64)
        self._trail = np.full((trail_points, 0, 2), np.nan)  # (samples, robots, 2) px
        self._trail_t = np.full(trail_points, np.nan)
        self._next = 0

    def make(self, view: CameraView) -> bytes:
        """The message for ``view``: header JSON and JPEG (see the module docstring)."""
        image = view.image
        height, width = image.shape[:2]
        scale = min(1.0, self.max_width / width)
        if scale < 1.0:
            size = (round(width * scale), round(height * scale))
            image = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
        ok, jpeg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        if not ok:
            raise BackendError("the camera view could not be encoded as JPEG")
        header = {
            "t_s": round(float(view.t_s), 3),
            "width": image.shape[1],
            "height": image.shape[0],
            "robots": self._robots(view, scale),
        }
        text = json.dumps(header, separators=(",", ":")).encode()
        return struct.pack(">I", len(text)) + text + jpeg.tobytes()

    def _robots(self, view: CameraView, scale: float) -> list[dict]:
        """Per robot: uid, pixel position, heading point, trail, states (JSON-ready)."""
        poses = view.poses
        n = len(poses.uid)
        ahead = np.column_stack(
            [
                poses.x_mm + HEADING_MM * np.cos(poses.theta_rad),
                poses.y_mm + HEADING_MM * np.sin(poses.theta_rad),
            ]
        )
        points = np.vstack([np.column_stack([poses.x_mm, poses.y_mm]), ahead])
        known = np.isfinite(points).all(axis=1)
        pixels = np.full_like(points, np.nan)
        if known.any():
            pixels[known] = view.calibration.to_pixels(points[known]) * scale
        here, heading = pixels[:n], pixels[n:]
        trails = self._remember(view.t_s, poses.uid, here)
        states = np.asarray(STATE_NAMES, dtype=object)[poses.state]
        program, led = _known_extras(poses, n)
        rows = zip(
            poses.uid.tolist(),
            _rounded(here),
            _rounded(heading),
            trails,
            states.tolist(),
            program,
            led,
            _rounded(np.column_stack([poses.x_mm, poses.y_mm])),
            np.round(np.degrees(poses.theta_rad), 1).tolist(),
            strict=True,
        )
        return [
            {
                "uid": uid,
                "px": xy,
                "head": head,
                "trail": trail,
                "state": state,
                "program": program_state,
                "led": colour,
                "mm": mm,
                "deg": None if deg != deg else deg,  # NaN -> null
            }
            for uid, xy, head, trail, state, program_state, colour, mm, deg in rows
        ]

    def _remember(self, t_s: float, uids: np.ndarray, pixels: np.ndarray) -> list[list]:
        """Add this frame's pixels to the trails; each robot's trail of the last ``trail_s``."""
        uids = np.asarray(uids, dtype=np.int64)
        if not np.array_equal(uids, self._uids):  # another swarm (a new connection): restart
            self._uids = uids.copy()
            self._trail = np.full((self._trail.shape[0], len(uids), 2), np.nan)
            self._trail_t[:] = np.nan
        slot = self._next % len(self._trail_t)
        self._next += 1
        self._trail[slot] = pixels
        self._trail_t[slot] = t_s
        order = np.argsort(self._trail_t)  # oldest first (NaN, never written, last)
        recent = order[self._trail_t[order] >= t_s - self.trail_s]
        trail = np.round(self._trail[recent], 1)  # (samples, robots, 2)
        return [
            [point for point in trail[:, k].tolist() if point[0] == point[0]]  # drop NaN
            for k in range(len(uids))
        ]


def _rounded(points: np.ndarray) -> list:
    """(n, 2) points to lists of [x, y] rounded to 0.1, None where unknown."""
    rounded = np.round(points, 1).tolist()
    return [None if xy[0] != xy[0] else xy for xy in rounded]


def _known_extras(poses, n: int) -> tuple[list, list]:
    """Each robot's program state name and LED colour, None where the backend does not know."""
    program: list = [None] * n
    led: list = [None] * n
    if isinstance(poses, Observation):
        if poses.program_state is not None and poses.program_states:
            names = poses.program_states
            program = [
                names[c] if 0 <= c < len(names) else str(c) for c in poses.program_state.tolist()
            ]
        if poses.led is not None:
            led = [led_colour(int(code)) for code in poses.led.tolist()]
    return program, led


class ViewPump:
    """Polls ``session.backend.camera_view()`` at ``fps`` and publishes each new view."""

    def __init__(self, session, fps: float = VIEW_FPS, maker: ViewMaker | None = None) -> None:
        self.session = session
        self.period_s = 1.0 / fps
        self.maker = maker or ViewMaker()
        self.published = 0
        self._stop = threading.Event()
        self._failed: set[str] = set()
        self._thread = threading.Thread(target=self._run, name="panel-view", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(5.0)

    def _run(self) -> None:
        due = time.monotonic()
        last_t: float | None = None
        while not self._stop.wait(max(0.0, due - time.monotonic())):
            due = max(due + self.period_s, time.monotonic())
            backend = self.session.backend
            if backend is None or backend.closed or self.session.listeners == 0:
                continue
            try:
                view = backend.camera_view()
                if view is None or view.t_s == last_t:
                    continue
                last_t = view.t_s
                data = self.maker.make(view)
            except BackendError:
                continue  # closed while being reopened on another port
            except Exception as error:  # a bug: said once, and the panel keeps serving
                kind = type(error).__name__
                if kind not in self._failed:
                    self._failed.add(kind)
                    self.session.note(f"the camera view failed: {kind}: {error}")
                continue
            self.session.publish_view(data)
            self.published += 1

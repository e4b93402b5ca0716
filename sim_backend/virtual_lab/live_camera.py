"""The virtual camera filming the live world, in its own thread, at a fixed rate in lab time.

Frame k is due at lab time ``start + k / fps``. When it is due the thread takes the world's
state (advanced to now, under the lab's lock), renders it outside the lock and publishes it,
stamped with the lab time of the state drawn (its tick / 31). A camera that cannot keep up
(rendering slower than ``fps`` lab frames per lab second at a high time scale) drops the
frames it missed, as a real one would: it skips to the latest due frame, the frame index
keeps counting, and ``dropped`` counts the gaps. Frames go to a ``stream.FramePublisher``
(in-process readers and the MJPEG server).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable

import numpy as np

from ohc_protocol.clock import LabClock

from .camera import CameraFrame, RobotPoses, VirtualCamera
from .stream import FramePublisher

# t_s, x_mm, y_mm, theta_rad (robots,) and optionally the LEDs (robots, 3) over the exposure
Snapshot = Callable[[], tuple]


class LiveCamera:
    """Films ``snapshot()`` (t_s, x_mm, y_mm, theta_rad[, led]) at ``fps`` lab frames per second."""

    def __init__(
        self,
        camera: VirtualCamera,
        tag_ids: np.ndarray,
        snapshot: Snapshot,
        clock: LabClock,
        fps: float,
        publisher: FramePublisher,
    ) -> None:
        self.camera = camera
        self.tag_ids = np.asarray(tag_ids, dtype=np.int64)
        self.fps = float(fps)
        self.publisher = publisher
        self.rendered = 0
        self.dropped = 0
        self.error: BaseException | None = None
        self._snapshot = snapshot
        self._clock = clock
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._film, name="virtual-camera", daemon=True)
        self._thread.start()

    def _film(self) -> None:
        clock, period = self._clock, 1.0 / self.fps
        start = clock.now()
        index = 0
        try:
            while clock.wait_until(start + index * period, self._stop.is_set):
                t_s, x, y, theta, *led = self._snapshot()
                poses = RobotPoses(x, y, theta, self.tag_ids, led=led[0] if led else None)
                image = self.camera.render(poses, index)
                self.publisher.publish(CameraFrame(image, t_s, index))
                self.rendered += 1
                due = math.floor((clock.now() - start) / period)  # the latest frame due now
                self.dropped += max(0, due - index - 1)
                index = max(index + 1, due)
        except BaseException as error:  # kept for the lab's status() to raise
            if not self._stop.is_set():
                self.error = error

    def close(self) -> None:
        """Stop filming (waits for the frame being rendered); idempotent."""
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=10.0)
        self.publisher.close()

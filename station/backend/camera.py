"""The station's camera side: an arena calibration from a frame, and a tracker fed in a thread.

``arena_from_image`` finds the corner tags in one frame and fits the pixel -> millimetre
calibration (``calibrate arena`` and a backend that calibrates itself at start both use it).
``CameraFeed`` reads a frame source in one thread (receiving and decoding) and runs the
frames through a ``TrackingPipeline`` in another, so both work at once; pose batches,
stamped in lab seconds of the station's clock, go to one reader through a bounded queue.
When tracking falls behind the camera, the oldest waiting frame is skipped (the newest is
what matters), and when the reader falls behind, the oldest batch. The frames the camera
numbered (a lab stream's X-Frame-Index) but the station did not track, skipped here or lost
on the way, are counted (``frames_untracked``) and, with a ``notify``, told in one line:
after the first LAG_FIRST_REPORT_S lab seconds, then at most every LAG_REPORT_EVERY_S.
"""

from __future__ import annotations

import contextlib
import queue
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, fields, replace

import numpy as np

from ohc_protocol.clock import LabClock
from station.backend.interface import Observation
from vision_tracker.arena import ArenaCalibration, ArenaLayout, Intrinsics, calibrate_arena
from vision_tracker.errors import ArenaCalibrationError
from vision_tracker.frames import Frame, to_gray
from vision_tracker.pipeline import TrackedFrame, TrackingPipeline
from vision_tracker.tag_detector import DetectorConfig, TagDetector
from vision_tracker.tracker import PoseBatch

POLL_S = 0.1  # how often a waiting thread looks whether the feed is closing
QUEUE_BATCHES = 256
FRAME_BACKLOG = 2  # frames waiting for the tracker; older ones are skipped
CORNER_TAG_MAX_PX = 600  # corner tags are larger than robots' and may be seen close up
CALIBRATION_FRAMES = 10  # frames tried for the corner tags before calibration counts as failed
LAG_FIRST_REPORT_S = 10.0  # lab s of frames before the first line about untracked frames
LAG_REPORT_EVERY_S = 60.0  # lab s between two such lines at most


def arena_from_image(
    image: np.ndarray,
    *,
    layout: ArenaLayout | None = None,
    intrinsics: Intrinsics | None = None,
    camera_height_mm: float | None = None,
    tag_height_mm: float = 0.0,
    detector: DetectorConfig | None = None,
) -> ArenaCalibration:
    """The arena calibration from one frame (grey or colour) showing the corner tags, found
    with ``detector`` (its family and detector; tags up to CORNER_TAG_MAX_PX a side)."""
    config = (detector or DetectorConfig()).model_copy(
        update={"max_tag_side_px": CORNER_TAG_MAX_PX}
    )
    layout = layout or ArenaLayout()
    corner_ids = np.array(sorted(layout.corner_tags), dtype=np.int64)
    height, width = image.shape[:2]
    return calibrate_arena(
        TagDetector(config).detect(to_gray(image), expected=corner_ids),
        (width, height),
        layout=layout,
        intrinsics=intrinsics,
        camera_height_mm=camera_height_mm,
        tag_height_mm=tag_height_mm,
    )


@dataclass(frozen=True)
class FeedFailure:
    """Why the camera feed stopped: what failed, in words a user can act on."""

    message: str


class CameraFeed:
    """Frames -> tracked pose batches in a thread; ``batches()`` yields them in lab seconds.

    Frame times are mapped to ``clock`` by one shift: the smallest delay seen between a frame's
    own time and its arrival (the first frame's, lowered whenever a frame comes sooner: a
    first frame held up by connecting or calibrating would otherwise stamp every later frame
    late, or ahead of the clock). A camera that stamps its frames in lab seconds (the virtual
    lab's stream) keeps its own spacing; one stamped on arrival (a device, a plain stream,
    seconds of the monotonic clock) stays stamped on arrival, which is lab time for hardware.
    ``make_pipeline(first_frame)`` builds the tracking pipeline (it may calibrate from it).
    """

    def __init__(
        self,
        frames: Iterator[Frame],
        make_pipeline: Callable[[Frame], TrackingPipeline],
        clock: LabClock,
        *,
        description: str = "camera",
        on_close: Callable[[], None] | None = None,
        notify: Callable[[str], None] | None = None,
    ) -> None:
        self.description = description
        self.clock = clock
        self.pipeline: TrackingPipeline | None = None
        self.frames_seen = 0
        self.frames_skipped = 0
        self.frames_untracked = 0  # numbered by the camera, not tracked (skipped or lost)
        self._notify = notify
        self._last_index: int | None = None
        self._lag = _LagWindow()
        self.batches_dropped = 0
        self.failure: FeedFailure | None = None
        self.latest: TrackedFrame | None = None  # the newest frame tracked (lab-s stamped)
        self._frames = frames
        self._make_pipeline = make_pipeline
        self._on_close = on_close
        self._queue: queue.Queue[PoseBatch] = queue.Queue(QUEUE_BATCHES)
        self._waiting: queue.Queue[tuple[Frame, float] | None] = queue.Queue(FRAME_BACKLOG)
        self._read_failure: Exception | None = None
        self._stop = threading.Event()
        self._started = threading.Event()
        self._offset: float | None = None
        self._reader = threading.Thread(target=self._read, name="camera-reader", daemon=True)
        self._thread = threading.Thread(target=self._run, name="camera-tracker", daemon=True)
        self._reader.start()
        self._thread.start()

    # ----- the threads -----------------------------------------------------------------
    def _read(self) -> None:
        """Receive and decode frames, stamping each with its arrival (lab s)."""
        try:
            for frame in self._frames:
                if self._stop.is_set():
                    return
                self._hand_over((frame, self.clock.now()))
        except Exception as error:  # the tracking thread reports it
            self._read_failure = error
        finally:
            self._hand_over(None)

    def _hand_over(self, item: tuple[Frame, float] | None) -> None:
        """Give the tracker a frame (or the end); skip the oldest waiting one if it lags."""
        self.frames_skipped += _put_newest(self._waiting, item)

    def _arrivals(self) -> Iterator[tuple[Frame, float]]:
        """The frames the reader hands over, until it ends (its error raised here)."""
        while not self._stop.is_set():
            try:
                item = self._waiting.get(timeout=POLL_S)
            except queue.Empty:
                continue
            if item is None:
                if self._read_failure is not None:
                    raise self._read_failure
                return
            yield item

    def _run(self) -> None:
        attempts = 0
        last_t = -float("inf")
        try:
            for frame, arrived in self._arrivals():
                if self._stop.is_set():
                    return
                if self.pipeline is None:
                    try:
                        self.pipeline = self._make_pipeline(frame)
                    except ArenaCalibrationError:
                        attempts += 1
                        if attempts < CALIBRATION_FRAMES:
                            continue  # a robot may hide a corner tag: try the next frame
                        raise
                    self._started.set()
                delay = arrived - frame.t_s
                self._offset = delay if self._offset is None else min(self._offset, delay)
                t_lab = max(frame.t_s + self._offset, last_t)  # never back in time
                last_t = t_lab
                tracked = self.pipeline.process(replace(frame, t_s=t_lab))
                self.latest = tracked
                self.frames_seen += 1
                self._count_untracked(frame.index, t_lab)
                self._put(observed(tracked))
            if not self._stop.is_set():
                self.failure = FeedFailure(
                    f"{self.description} stopped delivering frames after {self.frames_seen}"
                )
        except ArenaCalibrationError as error:
            self.failure = FeedFailure(
                f"{self.description}: cannot calibrate the arena from its frames ({attempts} "
                f"tried): {error}; a robot on a corner tag hides it: calibrate once with the "
                "corner tags clear (kilostation calibrate arena) and pass that calibration"
            )
        except Exception as error:  # reported to the reader, who stops the trial
            if not self._stop.is_set():
                self.failure = FeedFailure(f"{self.description} failed: {error}")
        finally:
            self._started.set()

    def _count_untracked(self, index: int, t_lab: float) -> None:
        """Count the frames the camera numbered between the last tracked one and this one;
        say how many went untracked once a report is due."""
        gap = 0 if self._last_index is None else max(index - self._last_index - 1, 0)
        self._last_index = index
        self.frames_untracked += gap
        line = self._lag.add(t_lab, gap)
        if line is not None and self._notify is not None:
            self._notify(f"{self.description}: {line}")

    def _put(self, batch: PoseBatch) -> None:
        """Queue a batch; when the reader has fallen behind, drop the oldest."""
        self.batches_dropped += _put_newest(self._queue, batch)

    # ----- the reader ------------------------------------------------------------------
    def wait_started(self, timeout_s: float) -> bool:
        """Wait (wall seconds) for the first frame; False if it did not come in time."""
        return self._started.wait(timeout_s) and self.failure is None

    def next_batch(self, timeout_s: float) -> PoseBatch | None:
        """The next batch within ``timeout_s`` wall seconds, or None."""
        try:
            return self._queue.get(timeout=timeout_s)
        except queue.Empty:
            return None

    def close(self, timeout_s: float = 5.0) -> None:
        """Stop the thread and release the source."""
        self._stop.set()
        if self._on_close is not None:
            self._on_close()
        deadline = time.monotonic() + timeout_s
        for thread in (self._thread, self._reader):
            if thread.is_alive() and threading.current_thread() is not thread:
                thread.join(max(0.0, deadline - time.monotonic()))

    @property
    def alive(self) -> bool:
        """Whether the thread still reads frames."""
        return self._thread.is_alive()


@dataclass
class _LagWindow:
    """Frames tracked and untracked since the last report, and when the next is due."""

    tracked: int = 0
    untracked: int = 0
    start_s: float | None = None
    due_s: float | None = None

    def add(self, t_s: float, untracked: int) -> str | None:
        """One tracked frame at ``t_s`` lab s after ``untracked`` untracked ones; the line to
        tell when a report is due and some frames went untracked (None otherwise)."""
        if self.start_s is None:
            self.start_s, self.due_s = t_s, t_s + LAG_FIRST_REPORT_S
        self.tracked += 1
        self.untracked += untracked
        if t_s < self.due_s:
            return None
        line = None
        if self.untracked:
            sent = self.tracked + self.untracked
            line = (
                f"tracked {self.tracked} of the {sent} frames the camera sent in the last "
                f"{t_s - self.start_s:.0f} lab s ({self.untracked} untracked: the station "
                "falls behind the camera or frames were lost on the way; a lower time scale "
                "or camera rate tracks them all)"
            )
            self.due_s = t_s + LAG_REPORT_EVERY_S
        else:
            self.due_s = t_s + LAG_FIRST_REPORT_S
        self.tracked = self.untracked = 0
        self.start_s = t_s
        return line


def observed(tracked: TrackedFrame) -> PoseBatch:
    """A tracked frame's poses; from a colour frame an ``Observation`` with the LEDs read."""
    poses, leds = tracked.poses, tracked.leds
    if leds is None:
        return poses
    return Observation(
        **{f.name: getattr(poses, f.name) for f in fields(PoseBatch)},
        led=leds.code,
        led_confidence=leds.confidence,
        led_levels=leds.levels,
        tracked=True,
    )


def _put_newest(into: queue.Queue, item) -> int:
    """Put ``item`` in a bounded queue, taking out the oldest items to make room; how many."""
    dropped = 0
    while True:
        try:
            into.put_nowait(item)
            return dropped
        except queue.Full:
            with contextlib.suppress(queue.Empty):
                into.get_nowait()
                dropped += 1

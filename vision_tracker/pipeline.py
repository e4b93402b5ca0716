"""Frames in, robot poses out: detection, roster, arena mapping and tracking in one pipeline.

Every ``full_scan_every`` frames (and whenever no robot is tracked, and again after a full
scan that found no robot: a blank or glitched frame) the whole frame is searched, which
finds new and re-appearing robots; in between only small regions are searched, which keeps
a 1080p swarm well above 30 frames/s: around each tracked robot's prediction, and, while
some robot of the roster is not tracked, around each lost robot's last place and each
tag-shaped quad the last full scan could not read (a robot it missed). With the ``auto``
detector AprilTag 3 reads the whole frame only on every ``WHOLE_FRAME_APRILTAG3_EVERY``-th
full scan that aruco left a robot unread on (it is slow on noisy frames), the unread quads
on every full scan, and regions of tracked robots.
Results come as a stream of ``TrackedFrame`` (iterate, or pass a callback) and as rows of
the trajectory table: run, t_s, tick, uid, x_mm, y_mm, theta_rad, state, where ``tick`` is
kilo_ticks (31 per second) since the first frame and ``state`` is seen, predicted or lost;
with colour frames also led (kilolib's RGB code) and led_confidence (0..1, NaN: not read).
On colour frames every tracked robot's LED is read where its pose puts it (``led_reader``)
and kept over the last frames in ``led_window`` (``led_window``: flashes).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ohc_protocol.kilolib import TICKS_PER_SECOND
from vision_tracker.arena import ArenaCalibration
from vision_tracker.detections import side_lengths
from vision_tracker.errors import ArenaCalibrationError, RosterError
from vision_tracker.frames import Frame, as_frame
from vision_tracker.led_reader import LedConfig, LedReader, LedReading
from vision_tracker.led_window import LedWindow
from vision_tracker.roster import Roster
from vision_tracker.tag_detector import Detections, DetectorConfig, TagDetector, merge
from vision_tracker.tracker import (
    LOST,
    STATE_NAMES,
    PoseBatch,
    Tracker,
    TrackerConfig,
    TrackEvent,
    wrap_angle,
)

if TYPE_CHECKING:
    import pandas as pd

# A search region spans 2.2 tag sides: the tag with its white margin turned 45 degrees
# (1.25 x 1.41 = 1.77 sides) plus room for the prediction to be off by a fifth of a side.
REGION_PER_TAG_SIDE = 2.2
TRAJECTORY_COLUMNS = ("run", "t_s", "tick", "uid", "x_mm", "y_mm", "theta_rad", "state")
LED_COLUMNS = ("led", "led_confidence")  # added when frames were colour
MAX_CANDIDATES = 32  # unread quads of a full scan searched again in the frames after it
WHOLE_FRAME_APRILTAG3_EVERY = 4  # full scans; auto's AprilTag 3 reads the whole frame on these
CANDIDATE_SIDES = (0.6, 1.6)  # a candidate's side, as a share of the robots' tag side


@dataclass(frozen=True)
class TrackedFrame:
    """One processed frame: the frame, its detections (px), which were robots, poses, events,
    and on a colour frame the LEDs read (one per pose, in the poses' order; else None)."""

    frame: Frame
    detections: Detections
    robot_rows: np.ndarray
    poses: PoseBatch
    events: tuple[TrackEvent, ...]
    full_scan: bool
    leds: LedReading | None = None


class TrackingPipeline:
    """Turns frames into robot poses with one detector, calibration, roster and tracker."""

    def __init__(
        self,
        calibration: ArenaCalibration,
        roster: Roster,
        detector: DetectorConfig | None = None,
        tracker: TrackerConfig | None = None,
        full_scan_every: int = 15,
        led: LedConfig | None = None,
    ) -> None:
        self.calibration = calibration
        self.roster = roster
        self.detector = TagDetector(detector)
        # robots missed are searched for between full scans with aruco alone when auto:
        # AprilTag 3 already tried them in the full scan, and is slow on noisy regions
        config = self.detector.config
        self._seeker = (
            TagDetector(config.model_copy(update={"detector": "aruco"}))
            if config.detector == "auto"
            else self.detector
        )
        self._full_scans = 0
        self.tracker = Tracker(roster.uids, roster.tags, tracker)
        self.led_reader = LedReader(led)
        self.led_window = LedWindow(roster.uids, self.led_reader.config.window_frames)
        self.full_scan_every = max(int(full_scan_every), 1)
        self._corner_ids = np.array(sorted(calibration.layout.corner_tags), dtype=np.int64)
        self._check_roster()
        self._reported_unknown: set[int] = set()
        self._reported_duplicate: set[int] = set()
        self.rejected_jumps: dict[int, int] = {}
        self._count = 0
        self._rescan = False  # the last full scan found no robot: search the next frame too
        self._t0: float | None = None
        self._region_side_px = self.detector.config.region_side_px
        self._tag_side_px: float | None = None
        self._candidates = np.zeros((0, 2))  # centres (M, 2) px of unread robot-sized quads

    def _check_roster(self) -> None:
        """Every roster tag must exist in the family and must not be a corner tag."""
        family = self.detector.config.family
        count = len(self.detector.dictionary.bytesList)
        where = self.roster.source
        foreign = self.roster.tags[self.roster.tags >= count]
        if len(foreign):
            raise RosterError(f"{where}: tag {foreign[0]} is not a {family} id (0 to {count - 1})")
        corners = self.roster.tags[np.isin(self.roster.tags, self._corner_ids)]
        if len(corners):
            raise RosterError(f"{where}: tag {corners[0]} is a corner tag of the arena calibration")

    def _detect(self, frame: Frame) -> tuple[Detections, bool]:
        """Search the whole frame, or only regions around robots tracked and robots missed."""
        tracked = self.tracker.tracked()
        if self._rescan or self._count % self.full_scan_every == 0 or not tracked.any():
            whole = self._full_scans % WHOLE_FRAME_APRILTAG3_EVERY == 0
            self._full_scans += 1
            return self.detector.detect(frame.image, self.roster.tags, whole_frame=whole), True
        rows = np.flatnonzero(tracked)
        pixels = self.calibration.to_pixels(self.tracker.predict(frame.t_s)[rows, :2])
        side = self._region_side_px
        found = self.detector.detect_near(frame.image, pixels, side, self.roster.tags[rows])
        if len(rows) < len(self.roster):
            found = merge(found, self._search_missed(frame, side))
        return found, False

    def _search_missed(self, frame: Frame, side: int) -> Detections:
        """Regions around lost robots' last places (for their own tags) and around the last
        full scan's unread quads (for any tag); the quads read are not searched again."""
        lost = np.flatnonzero(self.tracker.state == LOST)
        found = Detections.empty()
        if len(lost):
            places = self.calibration.to_pixels(self.tracker.pose[lost, :2])
            found = self._seeker.detect_near(frame.image, places, side, self.roster.tags[lost])
        if len(self._candidates):
            found = merge(found, self._seeker.detect_near(frame.image, self._candidates, side))
            near = np.abs(self._candidates[:, None, :] - found.centres[None, :, :]) <= side / 2
            self._candidates = self._candidates[~near.all(axis=-1).any(axis=1)]
        return found

    def _robot_sized(self, quads: np.ndarray) -> np.ndarray:
        """Centres (M, 2) of the unread quads about the size of a robot's tag, at most
        MAX_CANDIDATES of them, those closest to that size first."""
        if len(quads) == 0 or self._tag_side_px is None:
            return np.zeros((0, 2))
        ratio = side_lengths(quads) / self._tag_side_px
        low, high = CANDIDATE_SIDES
        fits = np.flatnonzero((ratio >= low) & (ratio <= high))
        best = fits[np.argsort(np.abs(np.log(ratio[fits])), kind="stable")][:MAX_CANDIDATES]
        return quads[best].mean(axis=1)

    def _learn_tag_size(self, detections: Detections, known: np.ndarray) -> None:
        """Size the search regions from the robots' tags as seen: room for any turn and motion."""
        if not known.any():
            return
        self._tag_side_px = float(np.median(side_lengths(detections.corners[known])))
        self._region_side_px = max(
            self.detector.config.region_side_px,
            int(np.ceil(REGION_PER_TAG_SIDE * self._tag_side_px)),
        )

    def process(self, frame: Frame) -> TrackedFrame:
        """Detect, identify, map and track the robots of one frame."""
        if self._t0 is None:
            self._t0 = frame.t_s
        height, width = frame.image.shape
        if (width, height) != tuple(self.calibration.image_size):
            w, h = self.calibration.image_size
            raise ArenaCalibrationError(
                f"frame {frame.index} is {width}x{height} px but the arena calibration is for "
                f"{w}x{h} px images; calibrate this camera setting again"
            )
        detections, full = self._detect(frame)
        self._count += 1
        lookup = self.roster.lookup(detections.ids)
        if full:
            self._learn_tag_size(detections, lookup.known)
            self._candidates = self._robot_sized(detections.candidates)
            self._rescan = not lookup.known.any()
        events = self._unknown_tags(frame.t_s, detections.ids[~lookup.known])
        rows = lookup.index[lookup.known]
        x, y, theta = self.calibration.poses(detections.corners[lookup.known])
        theta = wrap_angle(theta + self.roster.heading_offsets_rad[rows])
        tick = int(round((frame.t_s - self._t0) * TICKS_PER_SECOND))
        poses, tracker_events = self.tracker.update(
            frame.t_s, rows, np.column_stack([x, y, theta]), tick
        )
        events += self._once(tracker_events)
        leds = self._read_leds(frame, poses)
        return TrackedFrame(frame, detections, lookup.index, poses, tuple(events), full, leds)

    def _read_leds(self, frame: Frame, poses: PoseBatch) -> LedReading | None:
        """The LEDs of the robots with a pose, on a colour frame; kept in ``led_window``."""
        if frame.colour is None:
            return None
        at = np.column_stack([poses.x_mm, poses.y_mm, poses.theta_rad])
        leds = self.led_reader.read(frame.colour, self.calibration.to_pixels, at)
        self.led_window.add(frame.t_s, poses.uid, leds)
        return leds

    def process_image(self, image: np.ndarray, t_s: float) -> TrackedFrame:
        """Process one image (grey or colour uint8) taken at ``t_s`` seconds."""
        return self.process(as_frame((image, t_s), self._count))

    def _unknown_tags(self, t_s: float, ids: np.ndarray) -> list[TrackEvent]:
        """One event for each tag id not in the roster (nor a corner tag), the first time only."""
        strangers = set(np.setdiff1d(ids, self._corner_ids).tolist()) - self._reported_unknown
        self._reported_unknown |= strangers
        return [
            TrackEvent("unknown_tag", t_s, tag, None, f"tag {tag} is not in the roster; ignored")
            for tag in sorted(strangers)
        ]

    def _once(self, events: list[TrackEvent]) -> list[TrackEvent]:
        """Pass tracker events on; a duplicated tag, and a robot's rejected jumps, only once.

        Every rejected jump is still counted in ``rejected_jumps`` (uid -> count).
        """
        kept = []
        for event in events:
            if event.kind == "duplicate_tag":
                if event.tag in self._reported_duplicate:
                    continue
                self._reported_duplicate.add(event.tag)
            if event.kind == "rejected_jump":
                count = self.rejected_jumps.get(event.uid, 0)
                self.rejected_jumps[event.uid] = count + 1
                if count:
                    continue
            kept.append(event)
        return kept

    def run(
        self,
        frames: Iterable[Any],
        callback: Callable[[TrackedFrame], None] | None = None,
        progress: Callable[[int], None] | None = None,
        max_frames: int | None = None,
    ) -> Iterator[TrackedFrame]:
        """Process frames lazily; each result goes to ``callback`` (if any) and is yielded."""
        for index, item in enumerate(frames):
            if max_frames is not None and index >= max_frames:
                return
            result = self.process(as_frame(item, index))
            if callback is not None:
                callback(result)
            if progress is not None:
                progress(1)
            yield result


class TrajectoryTable:
    """Collects pose batches into the trajectory table (one row per robot per frame)."""

    def __init__(self, run: int = 0) -> None:
        self.run = int(run)
        self._parts: list[PoseBatch] = []
        self._leds: list[LedReading | None] = []

    def add(self, poses: PoseBatch, leds: LedReading | None = None) -> None:
        """Append one frame's poses (and the LEDs read with them, if any)."""
        if len(poses):
            self._parts.append(poses)
            self._leds.append(leds)

    def __len__(self) -> int:
        return sum(len(p) for p in self._parts)

    def to_frame(self) -> pd.DataFrame:
        """The rows as a DataFrame with the columns of the trajectory table."""
        import pandas as pd

        parts = self._parts
        sizes = [len(p) for p in parts]
        table = pd.DataFrame(
            {
                "run": np.full(sum(sizes), self.run, dtype=np.int64),
                "t_s": np.repeat([p.t_s for p in parts], sizes).astype(np.float64),
                "tick": np.repeat([p.tick for p in parts], sizes).astype(np.int64),
                "uid": _concat([p.uid for p in parts], np.int64),
                "x_mm": _concat([p.x_mm for p in parts], np.float64),
                "y_mm": _concat([p.y_mm for p in parts], np.float64),
                "theta_rad": _concat([p.theta_rad for p in parts], np.float64),
                "state": pd.Categorical.from_codes(
                    _concat([p.state for p in parts], np.int8) - 1, categories=list(STATE_NAMES[1:])
                ),
            },
            columns=list(TRAJECTORY_COLUMNS),
        )
        if any(leds is not None for leds in self._leds):
            read = [r or LedReading.unread(len(p)) for p, r in zip(parts, self._leds, strict=True)]
            table["led"] = _concat([r.code for r in read], np.uint8)
            table["led_confidence"] = _concat([r.confidence for r in read], np.float64)
        return table

    def write_parquet(self, path: Any) -> None:
        """Write the table as a Parquet file."""
        self.to_frame().to_parquet(path, index=False)


def _concat(arrays: list[np.ndarray], dtype: Any) -> np.ndarray:
    """Concatenate arrays, empty of the right type when there are none."""
    return np.concatenate(arrays).astype(dtype) if arrays else np.zeros(0, dtype)

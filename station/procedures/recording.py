"""Rerun recordings of trials and tracking: open a file-backed stream, stamp time, read back.

Every recording goes to an ``.rrd`` file through an explicit ``rr.RecordingStream`` (no
global state), so sim and real runs of one trial can share application and recording ids
and open side by side in the viewer. Time is stamped on two timelines: ``tick`` (kilo_ticks)
and ``time`` (seconds). A recording that cannot be written (Rerun's file writer gave up: a
full disk) is a RecordingError naming the file, at the next ``flush_recording`` or at the end.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pyarrow as pa
import rerun as rr

from station.errors import StationError
from vision_tracker.led_reader import code_levels

if TYPE_CHECKING:
    from vision_tracker.pipeline import TrackedFrame

APPLICATION_ID = "kilostation"
TICK_TIMELINE = "tick"
TIME_TIMELINE = "time"
# At most this long for Rerun to write what was logged: a file writer that died (a full disk)
# can leave a flush waiting for ever.
FLUSH_TIMEOUT_S = 20.0
DEAD_WRITER_S = 2.0  # ... and at most this long to close a stream whose writer already failed
_FAILED = "_kilostation_write_failed"  # set on a stream whose file could not be written


class RecordingError(StationError):
    """A recording file could not be written (what Rerun's file writer said is on stderr)."""


@contextlib.contextmanager
def open_recording(
    path: str | Path,
    recording_id: str | None = None,
    blueprint: rr.blueprint.BlueprintLike | None = None,
    application_id: str = APPLICATION_ID,
) -> Iterator[rr.RecordingStream]:
    """A recording stream saving to ``path``; the file is complete (indexed) once the block
    exits (a RecordingError then if it could not be written)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    stream = rr.RecordingStream(application_id, recording_id=recording_id)
    stream.save(str(path), default_blueprint=blueprint)
    try:
        yield stream
    finally:
        try:
            if not getattr(stream, _FAILED, False):  # said once is enough
                flush_recording(stream, path)
        finally:
            _disconnect(stream, path)


def _disconnect(stream: rr.RecordingStream, path: Path) -> None:
    """Close the stream's file, waiting at most FLUSH_TIMEOUT_S: on a full disk Rerun's
    disconnect can wait for ever on a file writer that died (seen under load), and a trial
    must still pause its swarm, say what it kept and exit (a RecordingError then, and Rerun's
    own exit handler, which would wait on the same writer, is unregistered)."""
    closer = threading.Thread(target=stream.disconnect, name="rerun-disconnect", daemon=True)
    closer.start()
    closer.join(DEAD_WRITER_S if getattr(stream, _FAILED, False) else FLUSH_TIMEOUT_S)
    if closer.is_alive():
        rr.unregister_shutdown()  # Rerun's exit handler would wait on that writer too
        failed = getattr(stream, _FAILED, False)
        setattr(stream, _FAILED, True)
        if not failed:
            raise RecordingError(
                f"{path}: the recording was not finished within {FLUSH_TIMEOUT_S:g} s (a full disk?)"
            )


def flush_recording(stream: rr.RecordingStream, path: str | Path) -> None:
    """Everything logged so far into the file ``path`` (what survives a crash); a
    RecordingError if Rerun's file writer has given up on it (or not finished in
    FLUSH_TIMEOUT_S)."""
    try:
        stream.flush(timeout_sec=FLUSH_TIMEOUT_S)
    except RuntimeError as error:  # Rerun's: "File-writer thread shut down prematurely"
        setattr(stream, _FAILED, True)
        raise RecordingError(f"{path}: the recording could not be written ({error})") from None


def set_time(
    stream: rr.RecordingStream, *, tick: int | None = None, seconds: float | None = None
) -> None:
    """Stamp what is logged next with a tick count and/or a time in seconds."""
    if tick is not None:
        stream.set_time(TICK_TIMELINE, sequence=int(tick))
    if seconds is not None:
        stream.set_time(TIME_TIMELINE, duration=float(seconds))


def read_entities(path: str | Path, content: str = "/**") -> dict[str, pa.Table]:
    """Everything a recording file holds under ``content``, one Arrow table per entity path."""
    from rerun.chunk import RrdReader

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(2, "no such recording", str(path))
    reader = RrdReader(str(path))
    batches: dict[str, list[pa.RecordBatch]] = {}
    for chunk in reader.stream().filter(content=content).to_chunks():
        batches.setdefault(str(chunk.entity_path), []).append(chunk.to_record_batch())
    return {entity: _concat(parts) for entity, parts in batches.items()}


def recording_ids(path: str | Path) -> list[tuple[str, str]]:
    """The (application id, recording id) of every recording in a file."""
    from rerun.chunk import RrdReader

    return [
        (entry.application_id, entry.recording_id) for entry in RrdReader(str(path)).recordings()
    ]


def _concat(parts: list[pa.RecordBatch]) -> pa.Table:
    """One table from record batches whose schemas may differ in the columns present."""
    tables = [pa.Table.from_batches([batch]) for batch in parts]
    return pa.concat_tables(tables, promote_options="permissive")


# ---- The arena as the viewer draws it ------------------------------------------------------
# Arena millimetres have y up; a Spatial2DView draws y down. Every arena entity (tracked or
# simulated) is logged at (x, -y), so the arena view looks like the overhead camera's image
# and a light-field image (row 0 = the arena's top edge) lines up with the robots.


def arena_view(x_mm: np.ndarray, y_mm: np.ndarray) -> np.ndarray:
    """Arena positions (mm, y up) as the viewer's points (N, 2): x right, y down."""
    return np.column_stack([np.asarray(x_mm, dtype=float), -np.asarray(y_mm, dtype=float)])


# ---- Tracking: camera image, detections, robot poses and trails -------------------------
# Camera things are logged in pixels under /camera, robots in arena millimetres under /arena.

CAMERA_ENTITY = "/camera"
ARENA_ENTITY = "/arena"
LEDS_ENTITY = f"{ARENA_ENTITY}/leds"  # the LEDs read, in their colours
LED_RADIUS_MM = 6.0
STATE_COLORS = np.array(
    [[128, 128, 128], [40, 180, 60], [240, 170, 20], [220, 40, 40]], dtype=np.uint8
)  # unseen, seen, predicted, lost
HEADING_LENGTH_MM = 25.0


def tracking_blueprint() -> rr.blueprint.Blueprint:
    """The camera view beside the arena view, with robots seen over time below."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Spatial2DView(origin=CAMERA_ENTITY, name="camera"),
                rrb.Spatial2DView(origin=ARENA_ENTITY, name="arena (mm)"),
            ),
            rrb.TimeSeriesView(origin="/tracking", name="tracking"),
            row_shares=[3, 1],
        )
    )


class Trails:
    """The last ``length`` positions (mm) of every robot by uid, as a ring of arrays.

    A frame in which a robot is missing or has no position (lost: NaN) is a gap: its trail
    is broken there, never drawn straight across the time it was not tracked.
    """

    def __init__(self, uids: np.ndarray, length: int = 60) -> None:
        self.uids = np.sort(np.asarray(uids, dtype=np.int64))
        self.points = np.full((len(self.uids), length, 2), np.nan)
        self._next = 0

    def push(self, uid: np.ndarray, x_mm: np.ndarray, y_mm: np.ndarray) -> None:
        """Add one frame of positions; robots not in this frame get a gap (NaN)."""
        slot = self._next % self.points.shape[1]
        self.points[:, slot] = np.nan
        rows = np.searchsorted(self.uids, uid)
        valid = (rows < len(self.uids)) & (self.uids[np.minimum(rows, len(self.uids) - 1)] == uid)
        self.points[rows[valid], slot, 0] = x_mm[valid]
        self.points[rows[valid], slot, 1] = y_mm[valid]
        self._next += 1

    def strips(self) -> tuple[list[np.ndarray], np.ndarray]:
        """One line strip (k, 2) per unbroken stretch of at least two known points, oldest
        first, and the uid of each (a robot with gaps has several strips)."""
        order = (np.arange(self.points.shape[1]) + self._next) % self.points.shape[1]
        ordered = self.points[:, order]
        known = ~np.isnan(ordered).any(axis=2)
        starts = known & ~np.pad(known, ((0, 0), (1, 0)))[:, :-1]  # a stretch begins here
        segment = np.cumsum(starts.ravel())[known.ravel()] - 1  # stretch of each known point
        pieces = np.split(ordered[known], np.flatnonzero(np.diff(segment)) + 1)
        owners = np.nonzero(starts)[0]
        keep = np.flatnonzero(np.bincount(segment, minlength=len(owners)) >= 2)
        return [pieces[i] for i in keep], self.uids[owners[keep]]


def log_tracked_frame(
    stream: rr.RecordingStream,
    tracked: TrackedFrame,
    trails: Trails | None = None,
    log_image: bool = True,
    jpeg_quality: int | None = 80,
) -> None:
    """Log one ``vision_tracker.pipeline.TrackedFrame``: image, tag outlines, poses, trails, events."""
    frame, poses, detections = tracked.frame, tracked.poses, tracked.detections
    set_time(stream, tick=poses.tick, seconds=frame.t_s)
    if log_image:
        colour = frame.colour
        image = rr.Image(frame.image if colour is None else colour[:, :, ::-1])
        stream.log(
            f"{CAMERA_ENTITY}/image", image.compress(jpeg_quality) if jpeg_quality else image
        )
    known = tracked.robot_rows >= 0
    outlines = np.concatenate([detections.corners, detections.corners[:, :1]], axis=1)
    stream.log(
        f"{CAMERA_ENTITY}/detections",
        rr.LineStrips2D(
            list(outlines),
            labels=[str(i) for i in detections.ids],
            colors=np.where(known[:, None], [40, 180, 60], [220, 40, 40]).astype(np.uint8),
        ),
    )
    positions = arena_view(poses.x_mm, poses.y_mm)
    colors = STATE_COLORS[poses.state]
    labels = [str(u) for u in poses.uid]
    stream.log(
        f"{ARENA_ENTITY}/robots",
        rr.Points2D(positions, radii=16.5, colors=colors, labels=labels),
    )
    headings = HEADING_LENGTH_MM * arena_view(np.cos(poses.theta_rad), np.sin(poses.theta_rad))
    stream.log(
        f"{ARENA_ENTITY}/headings", rr.Arrows2D(origins=positions, vectors=headings, colors=colors)
    )
    if tracked.leds is not None:
        log_leds(stream, poses, tracked.leds)
    if trails is not None:
        trails.push(poses.uid, poses.x_mm, poses.y_mm)
        strips, uids = trails.strips()
        stream.log(
            f"{ARENA_ENTITY}/trails",
            rr.LineStrips2D(
                [arena_view(s[:, 0], s[:, 1]) for s in strips], labels=[str(u) for u in uids]
            ),
        )
    stream.log("/tracking/robots_seen", rr.Scalars(float(np.sum(poses.state == 1))))
    for event in tracked.events:
        stream.log("/tracking/events", rr.TextLog(event.message, level=rr.TextLogLevel.WARN))


def log_leds(stream: rr.RecordingStream, poses, leds) -> None:
    """The LEDs read, as points in their colours (level 3 = 255) labelled with kilolib's
    code and confidence, at the robots read."""
    read = np.isfinite(leds.confidence)
    colours = (code_levels(leds.code[read]) * 85).astype(np.uint8)
    labels = [
        f"{u}: RGB {c} ({p:.2f})"
        for u, c, p in zip(poses.uid[read], leds.code[read], leds.confidence[read], strict=True)
    ]
    stream.log(
        LEDS_ENTITY,
        rr.Points2D(
            arena_view(poses.x_mm[read], poses.y_mm[read]),
            radii=LED_RADIUS_MM,
            colors=colours,
            labels=labels,
        ),
    )


# --- Trial logging: a swarm in the arena (sim runs under /sim, real runs under /real) -------
# Drawn as ``arena_view`` says; the field image is placed by a transform from
# (-width/2, -height/2) at ``mm_per_px``.

TRAIL_SAMPLES = 20


def trial_blueprint(root: str = "/sim") -> rr.blueprint.Blueprint:
    """The arena view of one trial over the swarm's best light value."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Spatial2DView(origin=f"{root}/arena", name=f"{root.strip('/')} arena"),
            rrb.TimeSeriesView(origin=f"{root}/best_light", name="swarm best light"),
            row_shares=[3, 1],
        )
    )


class TrialLogger:
    """Logs a swarm trial: field background, robots labelled by uid and coloured by search
    state, short trails, and the swarm's best light reading as a time series."""

    def __init__(
        self,
        stream: rr.RecordingStream,
        state_names: tuple[str, ...],
        root: str = "/sim",
        trail_samples: int = TRAIL_SAMPLES,
        body_radius_mm: float = 16.5,
        uids: np.ndarray | None = None,
    ) -> None:
        self.stream = stream
        self.root = root.rstrip("/")
        self.trail_samples = trail_samples
        self.radius = body_radius_mm
        # trails for every robot of ``uids``, or (None) of the first sample's robots
        self._trails = None if uids is None else Trails(np.asarray(uids), trail_samples)
        palette = _state_palette(len(state_names))
        stream.log(
            f"{self.root}/arena",
            rr.AnnotationContext(
                [
                    rr.AnnotationInfo(id=i, label=name, color=palette[i])
                    for i, name in enumerate(state_names)
                ]
            ),
            static=True,
        )

    def log_field(
        self, image: np.ndarray, width_mm: float, height_mm: float, mm_per_px: float
    ) -> None:
        """The light field as the arena's background (a grey-scale image, row 0 at the top)."""
        path = f"{self.root}/arena/field"
        self.stream.log(
            path,
            rr.Transform3D(translation=[-width_mm / 2, -height_mm / 2, 0.0], scale=mm_per_px),
            static=True,
        )
        self.stream.log(
            path, rr.Image(np.asarray(image, dtype=np.uint8), draw_order=-10.0), static=True
        )

    def log_obstacles(self, obstacles) -> None:
        """The arena's obstacles (x_min, y_min, x_max, y_max mm) as boxes, once."""
        if not obstacles:
            return
        rects = np.asarray(obstacles, dtype=float).reshape(-1, 4)
        mins = arena_view(rects[:, 0], rects[:, 3])  # the top-left corner in the view
        sizes = np.column_stack([rects[:, 2] - rects[:, 0], rects[:, 3] - rects[:, 1]])
        self.stream.log(
            f"{self.root}/arena/obstacles",
            rr.Boxes2D(mins=mins, sizes=sizes, colors=[(90, 60, 30)], draw_order=5.0),
            static=True,
        )

    def log_events(self, centres_mm: np.ndarray) -> None:
        """Where a moving or changing field's active events are at this sample (mm)."""
        centres = np.asarray(centres_mm, dtype=float).reshape(-1, 2)
        self.stream.log(
            f"{self.root}/arena/events",
            rr.Points2D(arena_view(centres[:, 0], centres[:, 1]), radii=8.0, colors=[(250, 60, 0)]),
        )

    def log_sample(
        self,
        tick: int,
        seconds: float,
        uid: np.ndarray,
        x_mm: np.ndarray,
        y_mm: np.ndarray,
        state: np.ndarray,
        best_light: float | None,
    ) -> None:
        """One sample of the swarm (one run): robots, trails, best light value (None: unknown)."""
        set_time(self.stream, tick=tick, seconds=seconds)
        view = arena_view(x_mm, y_mm)
        classes = np.asarray(state, dtype=np.uint16)
        self.stream.log(
            f"{self.root}/arena/robots",
            rr.Points2D(
                view,
                radii=self.radius,
                class_ids=classes,
                labels=[str(int(u)) for u in uid],
                show_labels=True,
            ),
        )
        uid = np.asarray(uid, dtype=np.int64)
        if self._trails is None:
            self._trails = Trails(uid, length=self.trail_samples)
        self._trails.push(uid, np.asarray(x_mm), np.asarray(y_mm))
        strips, strip_uids = self._trails.strips()
        if strips:
            strip_classes = _classes_of(strip_uids, uid, classes)
            self.stream.log(
                f"{self.root}/arena/trails",
                rr.LineStrips2D(
                    [arena_view(s[:, 0], s[:, 1]) for s in strips],
                    radii=1.0,
                    class_ids=strip_classes,
                ),
            )
        if best_light is not None:
            self.stream.log(f"{self.root}/best_light", rr.Scalars(float(best_light)))


def _classes_of(wanted: np.ndarray, uid: np.ndarray, classes: np.ndarray) -> np.ndarray:
    """The class of each ``wanted`` uid in this sample (0 for a robot not in it, e.g. lost)."""
    if len(uid) == 0:
        return np.zeros(len(wanted), dtype=classes.dtype)
    order = np.argsort(uid)
    at = np.minimum(np.searchsorted(uid[order], wanted), len(uid) - 1)
    return np.where(uid[order][at] == wanted, classes[order][at], 0).astype(classes.dtype)


def _state_palette(count: int) -> list[tuple[int, int, int]]:
    """Distinct colours for search states (the last one, success, in green)."""
    base = [(66, 135, 245), (245, 166, 35), (208, 2, 27), (155, 155, 155), (46, 204, 64)]
    colours = [base[i % len(base)] for i in range(count)]
    if count:
        colours[-1] = (46, 204, 64)
    return colours

"""Rerun recordings of trials and tracking: open a file-backed stream, stamp time, read back.

Every recording goes to an ``.rrd`` file through an explicit ``rr.RecordingStream`` (no
global state), so sim and real runs of one trial can share application and recording ids
and open side by side in the viewer. Time is stamped on two timelines: ``tick`` (kilo_ticks)
and ``time`` (seconds).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pyarrow as pa
import rerun as rr

APPLICATION_ID = "kilostation"
TICK_TIMELINE = "tick"
TIME_TIMELINE = "time"


@contextlib.contextmanager
def open_recording(
    path: str | Path,
    recording_id: str | None = None,
    blueprint: rr.blueprint.BlueprintLike | None = None,
    application_id: str = APPLICATION_ID,
) -> Iterator[rr.RecordingStream]:
    """A recording stream saving to ``path``; the file is complete (indexed) once the block exits."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    stream = rr.RecordingStream(application_id, recording_id=recording_id)
    stream.save(str(path), default_blueprint=blueprint)
    try:
        yield stream
    finally:
        stream.flush()
        stream.disconnect()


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


# --- Trial logging: a swarm in the arena (sim runs under /sim, real runs under /real) -------
#
# Arena millimetres are logged with y flipped (screen convention, y down) so that the light
# field image and the robots line up in a Spatial2DView: a robot at (x, y) mm is drawn at
# (x, -y); the field image (row 0 = the arena's top edge) is placed by a transform from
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
    ) -> None:
        self.stream = stream
        self.root = root.rstrip("/")
        self.trail_samples = trail_samples
        self.radius = body_radius_mm
        self._trail: list[np.ndarray] = []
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
        view = np.column_stack([x_mm, -np.asarray(y_mm)])
        self.stream.log(
            f"{self.root}/arena/robots",
            rr.Points2D(
                view,
                radii=self.radius,
                class_ids=np.asarray(state, dtype=np.uint16),
                labels=[str(int(u)) for u in uid],
                show_labels=True,
            ),
        )
        self._trail.append(view)
        self._trail = self._trail[-self.trail_samples :]
        if len(self._trail) >= 2:
            strips = np.stack(self._trail, axis=1)  # (robots, samples, 2)
            self.stream.log(
                f"{self.root}/arena/trails",
                rr.LineStrips2D(strips, radii=1.0, class_ids=np.asarray(state, dtype=np.uint16)),
            )
        if best_light is not None:
            self.stream.log(f"{self.root}/best_light", rr.Scalars(float(best_light)))


def _state_palette(count: int) -> list[tuple[int, int, int]]:
    """Distinct colours for search states (the last one, success, in green)."""
    base = [(66, 135, 245), (245, 166, 35), (208, 2, 27), (155, 155, 155), (46, 204, 64)]
    colours = [base[i % len(base)] for i in range(count)]
    if count:
        colours[-1] = (46, 204, 64)
    return colours

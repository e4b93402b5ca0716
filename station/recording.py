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

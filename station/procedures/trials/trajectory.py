"""The trial's trajectory table, written to Parquet as it is recorded, so that a crash keeps it.

Columns (DESIGN's): run, t_s, tick, uid, x_mm, y_mm, theta_rad, state, then where the backend
knows them light (int16, -1 before the first reading), led (kilolib's RGB code), where a
camera read the LEDs led_confidence (0..1, NaN: not read, led then 0) and, when a
simulated swarm is also tracked, track (the tracker's seen / predicted / lost code), and on a
camera's run of a program with ``led_states`` program_state (int8: the program's state the
camera read from the LED, -1: none, as an unknown colour or an unsure reading gives).
``state`` is the program's own state where the backend knows it (the simulator), else the
tracker's; the file's metadata names the codes (``kilostation.state_names``, and
``kilostation.program_states`` for program_state).

Rows go out at least every ``flush_every_s`` lab seconds, each flush a finished Parquet file
of its own (``trajectory.segments/part-NNNNNN.parquet``, renamed into place whole), so a
``kill -9`` loses at most that much. Segments are synced to the disk at most once a wall
second (``sync_every_s``: a sync costs tens of ms, and at 10x a lab second is 0.1 wall s), so
a power cut loses at most that much more; a segment torn by one is skipped by the readers. A normal end joins the segments into
``trajectory.parquet`` (one row group per segment) and removes them; ``read_trajectory``
reads a trial folder either way.
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from station.backend import Observation, PoseBatch
from station.outputs import write_durably
from vision_tracker.pipeline import TICKS_PER_SECOND, TRAJECTORY_COLUMNS
from vision_tracker.tracker import STATE_NAMES as TRACK_STATES

BASE_COLUMNS = TRAJECTORY_COLUMNS  # one trajectory table for tracking and trials
TRAJECTORY_FILE = "trajectory.parquet"  # a finished trial's trajectory
SEGMENTS_DIR = "trajectory.segments"  # a running (or cut off) trial's: one file per flush
SEGMENT_GLOB = "part-*.parquet"
STATE_NAMES_KEY = "kilostation.state_names"
PROGRAM_STATES_KEY = "kilostation.program_states"  # what program_state's codes mean


def row_columns(batch: PoseBatch) -> tuple[str, ...]:
    """The columns a batch like this one fills: the base ones and the extras it knows."""
    extra = []
    if isinstance(batch, Observation):
        if batch.light is not None:
            extra.append("light")
        if batch.led is not None:
            extra.append("led")
        if batch.led_confidence is not None:
            extra.append("led_confidence")
        if batch.program_state is not None and batch.tracked:
            extra.append("track")
        if batch.camera_program_state is not None:
            extra.append("program_state")
    return BASE_COLUMNS + tuple(extra)


def state_names(batch: PoseBatch) -> tuple[str, ...]:
    """What the ``state`` codes of a batch like this one mean."""
    if isinstance(batch, Observation) and batch.program_state is not None:
        return batch.program_states
    return TRACK_STATES


def batch_state(batch: PoseBatch) -> np.ndarray:
    """The ``state`` column of one batch: the program's state if known, else the tracker's."""
    if isinstance(batch, Observation) and batch.program_state is not None:
        return np.asarray(batch.program_state, dtype=np.int8)
    return np.asarray(batch.state, dtype=np.int8)


_TYPES = {
    "run": pa.int64(),
    "t_s": pa.float64(),
    "tick": pa.int64(),
    "uid": pa.int64(),
    "x_mm": pa.float64(),
    "y_mm": pa.float64(),
    "theta_rad": pa.float64(),
    "state": pa.int8(),
    "light": pa.int16(),
    "led": pa.uint8(),
    "led_confidence": pa.float64(),
    "track": pa.int8(),
    "program_state": pa.int8(),
}


def row_bytes(columns: tuple[str, ...] | None = None) -> int:
    """Bytes of one row of a trajectory table of ``columns`` (default: every column a
    trajectory can have)."""
    return sum(_TYPES[c].bit_width // 8 for c in (columns or _TYPES))


class TrajectoryWriter:
    """Appends pose batches to a trial's trajectory (one row per robot per sample): every
    flush a finished segment file, ``close()`` joins them into ``path``.

    ``on_flush()`` is called after every segment is on the disk. A write that fails (a full
    disk) is raised and kept in ``failure``; ``close()`` then leaves the segments as they
    are, as a crash would."""

    def __init__(
        self,
        path: str | Path,
        run: int = 0,
        flush_every_s: float = 1.0,
        on_flush: Callable[[], None] | None = None,
        sync_every_s: float = 1.0,
    ) -> None:
        self.path = Path(path)
        self.segments = self.path.parent / SEGMENTS_DIR
        self.run = int(run)
        self.flush_every_s = float(flush_every_s)
        self.on_flush = on_flush
        self.sync_every_s = float(sync_every_s)
        self.synced = True  # whether the last segment was synced to the disk
        self._synced_at = -float("inf")  # time.monotonic() of the last sync
        self.rows = 0
        self.samples = 0
        self.kept_rows = 0  # ... of them on the disk, and the trial time of the last one
        self.kept_samples = 0
        self.kept_t_s = 0.0
        self.columns: tuple[str, ...] | None = None
        self.state_names: tuple[str, ...] = ()
        self.program_states: tuple[str, ...] = ()  # names of program_state's codes
        self.failure: OSError | None = None
        self._pending: list[dict[str, np.ndarray]] = []
        self._pending_t = 0.0
        self._flushed_t: float | None = None
        self._segment = 0
        self.path.unlink(missing_ok=True)  # an earlier run's rows must not join this one's
        shutil.rmtree(self.segments, ignore_errors=True)

    def add(self, t_s: float, batch: PoseBatch) -> None:
        """One sample at trial time ``t_s`` (lab s since the start)."""
        if self.columns is None:
            self.columns = row_columns(batch)
            self.state_names = state_names(batch)
            if "program_state" in self.columns:
                self.program_states = tuple(batch.program_states)
            self._flushed_t = t_s
        n = len(batch)
        values = {
            "run": np.full(n, self.run, np.int64),
            "t_s": np.full(n, t_s, np.float64),
            "tick": np.full(n, int(round(t_s * TICKS_PER_SECOND)), np.int64),
            "uid": np.asarray(batch.uid, np.int64),
            "x_mm": np.asarray(batch.x_mm, np.float64),
            "y_mm": np.asarray(batch.y_mm, np.float64),
            "theta_rad": np.asarray(batch.theta_rad, np.float64),
            "state": batch_state(batch),
        }
        for column in self.columns[len(BASE_COLUMNS) :]:
            values[column] = _extra(batch, column, n)
        self._pending.append(values)
        self._pending_t = t_s
        self.rows += n
        self.samples += 1
        if t_s - self._flushed_t >= self.flush_every_s:
            self.flush()
            self._flushed_t = t_s

    def flush(self) -> None:
        """Write the pending rows as one segment file, then tell ``on_flush``."""
        if not self._pending:
            return
        table = pa.table(
            {
                c: pa.array(np.concatenate([p[c] for p in self._pending]), _TYPES[c])
                for c in self.columns
            },
            schema=self._schema(),
        )
        now = time.monotonic()
        self.synced = now - self._synced_at >= self.sync_every_s
        try:
            self.segments.mkdir(parents=True, exist_ok=True)
            write_durably(
                self.segments / f"part-{self._segment:06d}.parquet",
                lambda file: pq.write_table(table, file),
                sync=self.synced,
            )
        except OSError as error:
            self.failure = error
            raise
        if self.synced:
            self._synced_at = now
        self._segment += 1
        self._pending.clear()
        self.kept_rows, self.kept_samples, self.kept_t_s = self.rows, self.samples, self._pending_t
        if self.on_flush is not None:
            self.on_flush()

    def close(self) -> None:
        """Write what is pending and join the segments into ``path`` (an empty table if
        nothing came); after a failed write, leave the segments as they are."""
        if self.columns is None:
            self.columns = BASE_COLUMNS
            self.state_names = TRACK_STATES
        if self.failure is not None:
            return
        self.flush()
        join_segments(self.segments, self.path, self._schema())

    def _schema(self) -> pa.Schema:
        meta = {STATE_NAMES_KEY: json.dumps(list(self.state_names))}
        if self.program_states:
            meta[PROGRAM_STATES_KEY] = json.dumps(list(self.program_states))
        return pa.schema([(c, _TYPES[c]) for c in self.columns], metadata=meta)


def write_tracked_table(frame, path: str | Path) -> Path:
    """A tracker's table (``TrajectoryTable.to_frame``: ``state`` by name) written as a trial
    writes its trajectory: the same column types, ``state`` the tracker's int8 code, the
    metadata naming the codes; ``kilostation track`` writes its file so."""
    import pandas as pd

    codes = pd.Categorical(frame["state"], categories=TRACK_STATES).codes.astype(np.int8)
    columns = {c: codes if c == "state" else frame[c].to_numpy() for c in frame.columns}
    meta = {STATE_NAMES_KEY: json.dumps(list(TRACK_STATES))}
    schema = pa.schema([(c, _TYPES[c]) for c in frame.columns], metadata=meta)
    table = pa.table({c: pa.array(v, _TYPES[c]) for c, v in columns.items()}, schema=schema)
    path = Path(path)
    write_durably(path, lambda file: pq.write_table(table, file))
    return path


def segment_files(segments: Path) -> list[Path]:
    """The finished segment files of a segments folder, in the order they were written."""
    return sorted(segments.glob(SEGMENT_GLOB)) if segments.is_dir() else []


def join_segments(segments: Path, path: Path, schema: pa.Schema | None = None) -> Path:
    """The readable segments as one Parquet file ``path`` (a row group each), written
    durably; then the segments folder is removed. ``schema``: that of an empty file."""
    tables = [t for t in map(_read_segment, segment_files(segments)) if t is not None]
    if not tables and schema is None:
        raise FileNotFoundError(2, "no readable trajectory segment", str(segments))
    schema = tables[0].schema if tables else schema

    def write(file) -> None:
        with pq.ParquetWriter(file, schema) as out:
            if not tables:
                out.write_table(schema.empty_table())
            for table in tables:
                out.write_table(table.cast(schema))

    write_durably(path, write)
    shutil.rmtree(segments, ignore_errors=True)
    return path


def trajectory_source(folder: str | Path) -> Path | None:
    """Where a trial folder's trajectory is: ``trajectory.parquet`` (a finished trial), else
    its segments folder (a trial cut off by a crash or a full disk), else None."""
    folder = Path(folder)
    if (folder / TRAJECTORY_FILE).is_file():
        return folder / TRAJECTORY_FILE
    if segment_files(folder / SEGMENTS_DIR):
        return folder / SEGMENTS_DIR
    return None


def read_trajectory(folder: str | Path) -> pa.Table:
    """A trial folder's trajectory table, finished or cut off (its segments joined in
    order); the schema's metadata names the state codes (``table_state_names``)."""
    source = trajectory_source(folder)
    if source is None:
        raise FileNotFoundError(2, f"no {TRAJECTORY_FILE} nor {SEGMENTS_DIR}", str(folder))
    if source.is_file():
        return pq.read_table(source)
    tables = [table for table in map(_read_segment, segment_files(source)) if table is not None]
    if not tables:
        raise FileNotFoundError(2, "no readable trajectory segment", str(source))
    return pa.concat_tables([t.cast(tables[0].schema) for t in tables])


def _read_segment(part: Path) -> pa.Table | None:
    """One segment's table; None for one a power cut tore (written but never synced)."""
    try:
        return pq.read_table(part)
    except (OSError, pa.ArrowInvalid):
        return None


def table_state_names(table: pa.Table) -> tuple[str, ...]:
    """What the ``state`` codes of a trajectory table mean (its metadata), or () if unsaid."""
    raw = (table.schema.metadata or {}).get(STATE_NAMES_KEY.encode())
    return tuple(json.loads(raw)) if raw else ()


def table_program_states(table: pa.Table) -> tuple[str, ...]:
    """What the ``program_state`` codes of a trajectory table mean, or () if it has none."""
    raw = (table.schema.metadata or {}).get(PROGRAM_STATES_KEY.encode())
    return tuple(json.loads(raw)) if raw else ()


def remove_trajectory(folder: str | Path) -> None:
    """Remove a trial folder's trajectory, finished or in segments."""
    folder = Path(folder)
    (folder / TRAJECTORY_FILE).unlink(missing_ok=True)
    shutil.rmtree(folder / SEGMENTS_DIR, ignore_errors=True)


def _extra(batch: PoseBatch, column: str, n: int) -> np.ndarray:
    """An extra column of one batch (its default where this batch does not know it)."""
    if column == "track":
        return np.asarray(batch.state, np.int8)
    value = getattr(batch, "camera_program_state" if column == "program_state" else column, None)
    if value is None:
        missing = {"light": -1, "led_confidence": np.nan, "program_state": -1}.get(column, 0)
        return np.full(n, missing, _TYPES[column].to_pandas_dtype())
    return np.asarray(value).astype(_TYPES[column].to_pandas_dtype())

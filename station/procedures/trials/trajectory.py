"""The trial's trajectory table, written to Parquet as it is recorded.

Columns (DESIGN's): run, t_s, tick, uid, x_mm, y_mm, theta_rad, state, then where the backend
knows them light (int16, -1 before the first reading), led (kilolib's RGB code), where a
camera read the LEDs led_confidence (0..1, NaN: not read, led then 0) and, when a
simulated swarm is also tracked, track (the tracker's seen / predicted / lost code). ``state``
is the program's own state where the backend knows it (the simulator), else the tracker's;
the file's metadata names the codes. Rows go out as a row group at least every
``flush_every_s`` lab seconds, so an interrupted trial loses at most that much.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from station.backend import Observation, PoseBatch
from vision_tracker.pipeline import TICKS_PER_SECOND, TRAJECTORY_COLUMNS
from vision_tracker.tracker import STATE_NAMES as TRACK_STATES

BASE_COLUMNS = TRAJECTORY_COLUMNS  # one trajectory table for tracking and trials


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
}


class TrajectoryWriter:
    """Appends pose batches to ``path`` (one row per robot per sample), flushing as it goes."""

    def __init__(self, path: str | Path, run: int = 0, flush_every_s: float = 1.0) -> None:
        self.path = Path(path)
        self.run = int(run)
        self.flush_every_s = float(flush_every_s)
        self.rows = 0
        self.samples = 0
        self.columns: tuple[str, ...] | None = None
        self.state_names: tuple[str, ...] = ()
        self._writer: pq.ParquetWriter | None = None
        self._pending: list[dict[str, np.ndarray]] = []
        self._flushed_t: float | None = None

    def add(self, t_s: float, batch: PoseBatch) -> None:
        """One sample at trial time ``t_s`` (lab s since the start)."""
        if self.columns is None:
            self.columns = row_columns(batch)
            self.state_names = state_names(batch)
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
        self.rows += n
        self.samples += 1
        if t_s - self._flushed_t >= self.flush_every_s:
            self.flush()
            self._flushed_t = t_s

    def flush(self) -> None:
        """Write the pending rows as one row group."""
        if not self._pending:
            return
        table = pa.table(
            {
                c: pa.array(np.concatenate([p[c] for p in self._pending]), _TYPES[c])
                for c in self.columns
            },
            schema=self._schema(),
        )
        if self._writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = pq.ParquetWriter(self.path, table.schema)
        self._writer.write_table(table)
        self._pending.clear()

    def close(self) -> None:
        """Write what is pending and finish the file (an empty table if nothing came)."""
        if self.columns is None:
            self.columns = BASE_COLUMNS
            self.state_names = TRACK_STATES
        self.flush()
        if self._writer is None:
            pq.write_table(self._schema().empty_table(), self.path)
            return
        self._writer.close()
        self._writer = None

    def _schema(self) -> pa.Schema:
        meta = {"kilostation.state_names": json.dumps(list(self.state_names))}
        return pa.schema([(c, _TYPES[c]) for c in self.columns], metadata=meta)


def _extra(batch: PoseBatch, column: str, n: int) -> np.ndarray:
    """An extra column of one batch (its default where this batch does not know it)."""
    if column == "track":
        return np.asarray(batch.state, np.int8)
    value = getattr(batch, column, None)
    if value is None:
        missing = {"light": -1, "led_confidence": np.nan}.get(column, 0)
        return np.full(n, missing, _TYPES[column].to_pandas_dtype())
    return np.asarray(value).astype(_TYPES[column].to_pandas_dtype())

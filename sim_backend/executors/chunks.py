"""Running a study's chunks through an executor into its part store (the missing ones only)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import pandas as pd

from sim_backend.executors.base import Executor, ShouldStop, TaskFn
from sim_backend.executors.local import LocalExecutor
from sim_backend.executors.parts import PartStore

Tables = dict[str, pd.DataFrame]


@dataclass(frozen=True)
class ChunkWork:
    """One chunk to compute: its key in the part store, the task's item, its size in work units."""

    key: str
    item: Any
    work: int
    store: PartStore | None = None


def is_pending(chunk: ChunkWork) -> bool:
    """Whether the chunk is still to compute (always, without a store)."""
    return chunk.store is None or not chunk.store.has(chunk.key)


def pending(chunks: Sequence[ChunkWork]) -> list[ChunkWork]:
    """The chunks still to compute."""
    return [chunk for chunk in chunks if is_pending(chunk)]


def run_chunks(
    fn: TaskFn,
    chunks: Sequence[ChunkWork],
    executor: Executor | None = None,
    progress: Callable[[int], None] | None = None,
    stop: ShouldStop | None = None,
) -> list[Tables | None]:
    """Compute the pending chunks (``fn(item, report, should_stop)`` returns a chunk's tables),
    writing each to its store as it arrives; every chunk's tables, None for one not finished.

    Chunks with a store are read back from it, those computed now too, so a study resumed from
    its parts gives the same rows as one run at a stretch. A stop request ends it early.
    """
    todo = [index for index, chunk in enumerate(chunks) if is_pending(chunk)]
    fresh: dict[int, Tables] = {}
    items = [chunks[index].item for index in todo]
    for position, tables in (executor or LocalExecutor()).run(fn, items, progress, stop):
        chunk = chunks[todo[position]]
        if chunk.store is None:
            fresh[todo[position]] = tables
        else:
            chunk.store.write(chunk.key, tables)
    return [
        fresh.get(index)
        if chunk.store is None
        else (chunk.store.read(chunk.key) if chunk.store.has(chunk.key) else None)
        for index, chunk in enumerate(chunks)
    ]

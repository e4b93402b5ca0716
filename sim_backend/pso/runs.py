"""The particle study into its table of runs, chunk by chunk on an executor, each finished
chunk kept as a part so that a study run again computes only the chunks missing."""

from __future__ import annotations

from collections.abc import Callable

import pandas as pd

from sim_backend.executors.base import Executor, Report, ShouldStop
from sim_backend.executors.chunks import ChunkWork, run_chunks
from sim_backend.executors.parts import PartStore
from sim_backend.pso.config import StudyConfig
from sim_backend.pso.study import Scenario, chunk_task, study_items
from sim_backend.pso.tables import runs_table

RESULT_TABLES = ("runs",)


def chunk_rows(
    item: tuple[StudyConfig, Scenario, int], report: Report, should_stop: ShouldStop
) -> dict[str, pd.DataFrame]:
    """One chunk as an executor task: its rows of the runs table."""
    return {"runs": runs_table(item[0], [chunk_task(item, report, should_stop)])}


def chunk_work(config: StudyConfig, store: PartStore | None = None) -> list[ChunkWork]:
    """The study's chunks as work for an executor (sized in runs), kept in ``store``."""
    work = []
    for item in study_items(config):
        _, scenario, chunk = item
        key = f"{scenario.function}_{scenario.algorithm}_noise{scenario.noise!r}_chunk{chunk}"
        runs = min(config.chunk_runs, config.runs - chunk * config.chunk_runs)
        work.append(ChunkWork(key=key, item=item, work=runs, store=store))
    return work


def run_study(
    config: StudyConfig,
    executor: Executor | None = None,
    progress: Callable[[int], None] | None = None,
    stop: ShouldStop | None = None,
    store: PartStore | None = None,
) -> pd.DataFrame | None:
    """The runs table of every chunk that finished (None if none did), in study order; with a
    ``store``, only the chunks not in it are computed, each written there as it finishes."""
    tables = run_chunks(chunk_rows, chunk_work(config, store), executor, progress, stop)
    finished = [chunk["runs"] for chunk in tables if chunk is not None]
    return pd.concat(finished, ignore_index=True) if finished else None


def finished_runs(config: StudyConfig, store: PartStore) -> int:
    """The runs already in ``store`` (a resumed study's head start)."""
    return sum(work.work for work in chunk_work(config, store) if store.has(work.key))

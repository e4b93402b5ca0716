"""Running a sweep: every point's chunks through one executor, each point's parts in its folder.

All the points' chunks go to the executor together, so a cluster is kept busy across points.
Point ``pNNN`` keeps its parts under ``points/pNNN/parts`` of the sweep's folder: a sweep run
again computes only the missing chunks, and a point whose settings changed is refused.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from sim_backend.executors.base import Executor, ShouldStop
from sim_backend.executors.chunks import run_chunks
from sim_backend.executors.parts import PARTS_FOLDER, PartStore
from sim_backend.study.runner import RESULT_TABLES, chunk_tables, chunk_work, total_robot_ticks
from sim_backend.study.summary import SUMMARY_COLUMNS, summarise
from sim_backend.sweep.spec import Sweep, SweepPoint

METRICS = ("success_pct", "near_min_pct", "t_first_success_s", "t_half_success_s")


@dataclass(frozen=True)
class SweepResult:
    """The sweep's table (one row per point x algorithm x condition) and how much finished."""

    table: pd.DataFrame
    points_total: int
    points_complete: int

    @property
    def complete(self) -> bool:
        """Whether every point finished all its runs."""
        return self.points_complete == self.points_total


def point_store(out: Path, point: SweepPoint) -> PartStore:
    """The part store of one point under the sweep's folder."""
    return PartStore.open(
        out / "points" / point.name / PARTS_FOLDER,
        point.study.model_dump(mode="json"),
        RESULT_TABLES,
        what=f"--out {out}: point {point.name}",
    )


def sweep_robot_ticks(sweep: Sweep) -> int:
    """The sweep's size in robot-ticks."""
    return sum(total_robot_ticks(point.study) for point in sweep.points)


def finished_sweep_ticks(sweep: Sweep, out: Path) -> int:
    """The robot-ticks of the chunks already under ``out`` (a resumed sweep's head start)."""
    total = 0
    for point in sweep.points:
        store = point_store(out, point)
        total += sum(w.work for w in chunk_work(point.study, store) if store.has(w.key))
    return total


def run_sweep(
    sweep: Sweep,
    out: Path,
    executor: Executor | None = None,
    progress: Callable[[int], None] | None = None,
    stop: ShouldStop | None = None,
) -> SweepResult:
    """Every point's missing chunks on ``executor``, then the table of every point that has
    finished runs (a stop request ends the sweep early and keeps what finished)."""
    stores = [point_store(out, point) for point in sweep.points]
    works = [
        chunk_work(point.study, store) for point, store in zip(sweep.points, stores, strict=True)
    ]
    flat = [work for point_works in works for work in point_works]
    tables = run_chunks(chunk_tables, flat, executor, progress, stop)
    rows, complete, start = [], 0, 0
    for point, point_works in zip(sweep.points, works, strict=True):
        chunks = tables[start : start + len(point_works)]
        start += len(point_works)
        finished = [chunk["runs"] for chunk in chunks if chunk is not None]
        complete += len(finished) == len(chunks)
        if finished:
            rows.append(point_rows(point, sweep.swept, pd.concat(finished, ignore_index=True)))
            rows[-1]["complete"] = len(finished) == len(chunks)
    table = pd.concat(rows, ignore_index=True) if rows else pd.DataFrame()
    return SweepResult(table=table, points_total=len(sweep.points), points_complete=complete)


def point_rows(point: SweepPoint, swept: tuple[str, ...], runs: pd.DataFrame) -> pd.DataFrame:
    """One point's summary rows, led by its name and the swept values the summary lacks."""
    summary = summarise(runs)
    summary["near_min_pct"] = (
        100.0
        * summary["successes_near_min"]
        / (summary["robots"] * summary["runs"]).astype(np.float64)
    )
    lead = {"point": point.name}
    for key in swept:
        if key not in SUMMARY_COLUMNS and key != "algorithm":
            lead[key] = point.values[key]
    for position, (key, value) in enumerate(lead.items()):
        summary.insert(position, key, value)
    return summary

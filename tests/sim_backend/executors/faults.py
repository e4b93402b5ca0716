"""Executor tasks that fail on purpose, importable by Ray's worker processes."""

from __future__ import annotations

import os
from pathlib import Path

from sim_backend.study.runner import chunk_tables


def die_once_midway(item, report, should_stop):
    """The swarm study's chunk task, except that the first attempt of each chunk kills its
    worker process after its first progress report (as a lost node would)."""
    marks, inner = item
    mark = Path(marks) / inner[1].key

    def report_then_die(units: int) -> None:
        report(units)
        if not mark.exists():
            mark.touch()
            os._exit(1)

    return chunk_tables(inner, report_then_die, should_stop)

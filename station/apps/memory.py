"""Refusing, before any work, a study too large for this machine's memory: one line saying
how much it would need and how much there is (the estimate is the study's ``Footprint``)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from station.apps.options import OptionError

MEMINFO = Path("/proc/meminfo")


def available_bytes() -> int | None:
    """Memory this machine can give a new process now (Linux's MemAvailable; else the free
    physical pages), or None when neither is known."""
    try:
        for line in MEMINFO.read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def describe_bytes(count: float) -> str:
    """A byte count as a person reads it: ``512 B``, ``3.2 GB``, ``1.9e+04 TB``."""
    for unit in ("B", "kB", "MB", "GB"):
        if count < 1000:
            return f"{count:.0f} {unit}" if unit == "B" else f"{count:.1f} {unit}"
        count /= 1000
    return f"{count:.3g} TB"


def local_workers(args: argparse.Namespace) -> int:
    """How many chunks the executor options run at once on this machine (Ray on a cluster
    runs them on its own nodes: one here, for the results)."""
    if getattr(args, "executor", "local") == "local":
        return getattr(args, "workers", None) or 1
    return 1 if getattr(args, "ray_address", None) else (getattr(args, "workers", None) or 1)


def check_memory(needed: int, what: str, lower: str) -> None:
    """Refuse ``what`` (e.g. ``pso-study of 100 runs x ...``) when it would need more memory
    than is available; ``lower`` names the options that shrink it."""
    available = available_bytes()
    if available is not None and needed > available:
        raise OptionError(
            f"{what} would need about {describe_bytes(needed)} of memory, more than the "
            f"{describe_bytes(available)} available; lower {lower}"
        )

"""Backends for the calibration tests: the virtual lab's physical robots, filmed and tracked."""

from __future__ import annotations

from sim_backend.world.config import WorldConfig
from station.backend.sim import SimBackend
from vision_tracker.roster import Roster


def spread_out(robots: int, seed: int, spacing_mm: float = 150.0) -> WorldConfig:
    """A world with the robots on a grid far enough apart not to touch while calibrating."""
    return WorldConfig(
        robots=robots, seed=seed, formation={"kind": "grid", "spacing_mm": spacing_mm}
    )


def tag_backend(uids, tags, seed: int = 3, **options) -> SimBackend:
    """Physical robots with ``uids`` carrying ``tags``, tracked by their tags alone."""
    return SimBackend(
        spread_out(len(uids), seed),
        uids=[int(u) for u in uids],
        physical=True,
        tracked=True,
        tags=[int(t) for t in tags],
        roster=Roster.from_tags([int(t) for t in tags]),
        camera_fps=4.0,
        **options,
    )


def robot_backend(uids, seed: int = 3, spacing_mm: float = 200.0, **options) -> SimBackend:
    """Physical robots tracked by a roster of their uids (tag = uid)."""
    uids = [int(u) for u in uids]
    return SimBackend(
        spread_out(len(uids), seed, spacing_mm),
        uids=uids,
        physical=True,
        tracked=True,
        tags=uids,
        roster=Roster.from_tags(uids),
        **({"camera_fps": 4.0} | options),
    )


def broken(backend: SimBackend, row: int) -> None:
    """Make robot ``row`` one whose motors move it at no value (a truth tests may change)."""
    from sim_backend.world.motion import OFF_L, OFF_R

    backend.live.world.profiles[0, row, [OFF_L, OFF_R]] = 1000.0


def counting_cancel(after: int):
    """A cancel callable that turns true on its ``after``-th call."""
    calls = iter(range(1, 10**9))
    return lambda: next(calls) >= after


__all__ = [
    "broken",
    "counting_cancel",
    "robot_backend",
    "spread_out",
    "tag_backend",
]

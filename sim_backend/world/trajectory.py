"""Sampling a running world into trajectories (one row per robot per sample, DESIGN.md columns)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pandas as pd

from sim_backend.world.config import TICKS_PER_SECOND
from sim_backend.world.world import World, WorldState

TRAJECTORY_COLUMNS = ["run", "t_s", "tick", "uid", "x_mm", "y_mm", "theta_rad", "state", "light"]


def sample_ticks(total_ticks: int, every: int) -> np.ndarray:
    """Tick 0, every ``every`` ticks, and the last tick."""
    ticks = np.arange(0, total_ticks + 1, max(1, every))
    if ticks[-1] != total_ticks:
        ticks = np.append(ticks, total_ticks)
    return ticks


def iter_samples(world: World, total_ticks: int, every: int) -> Iterator[WorldState]:
    """Advance the world to ``total_ticks``, yielding a snapshot at each sample tick."""
    for tick in sample_ticks(total_ticks, every):
        if tick > world.tick:
            world.run(int(tick - world.tick))
        yield world.state()


def trajectory_rows(state: WorldState, uid: np.ndarray, first_run: int = 0) -> pd.DataFrame:
    """One snapshot as trajectory rows (every run and robot)."""
    runs, n = state.x_mm.shape
    return pd.DataFrame(
        {
            "run": np.repeat(np.arange(first_run, first_run + runs), n),
            "t_s": np.full(runs * n, state.tick / TICKS_PER_SECOND),
            "tick": np.full(runs * n, state.tick, dtype=np.int64),
            "uid": uid.ravel(),
            "x_mm": state.x_mm.ravel(),
            "y_mm": state.y_mm.ravel(),
            "theta_rad": state.theta_rad.ravel(),
            "state": state.state.ravel(),
            "light": state.light.ravel(),
        },
        columns=TRAJECTORY_COLUMNS,
    )

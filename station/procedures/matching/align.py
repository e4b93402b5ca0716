"""One clock for a real run and its ensemble: both resampled per robot onto one time grid.

Trajectory tables (DESIGN's columns) become arrays shaped (runs, samples, robots); the real
run is shifted by the context's offset (its sample at t_s is placed at t_s - offset_s) and
both are interpolated linearly onto a regular grid inside the span they share. A robot is
unknown (NaN) where it was lost for longer than ``max_gap_s`` or outside its samples; no
value is extrapolated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from station.procedures.matching.errors import MatchError

REQUIRED_COLUMNS = ("run", "t_s", "uid", "x_mm", "y_mm", "theta_rad")
UNKNOWN_STATE = -1


@dataclass(frozen=True)
class Cube:
    """A trajectory table as arrays (runs, samples, robots) on its own sample times (s)."""

    t_s: np.ndarray  # (samples,) sorted union of the table's times
    runs: np.ndarray  # (runs,) run labels
    x_mm: np.ndarray
    y_mm: np.ndarray
    theta_rad: np.ndarray
    state: np.ndarray  # int, UNKNOWN_STATE where the table has none


@dataclass(frozen=True)
class Track:
    """Poses on the common grid, (runs, samples, robots); NaN where the robot is unknown."""

    x_mm: np.ndarray
    y_mm: np.ndarray
    theta_rad: np.ndarray
    state: np.ndarray  # int16, UNKNOWN_STATE where unknown

    @property
    def known(self) -> np.ndarray:
        """Where the pose is known (runs, samples, robots)."""
        return ~np.isnan(self.x_mm)

    def first_runs(self, count: int) -> Track:
        """The first ``count`` runs (views)."""
        return Track(
            self.x_mm[:count], self.y_mm[:count], self.theta_rad[:count], self.state[:count]
        )


@dataclass(frozen=True)
class Aligned:
    """The real run (one run) and the ensemble (N runs) on one grid of times ``t_s`` (s from RUN)."""

    t_s: np.ndarray  # (samples,)
    uid: np.ndarray  # (robots,)
    offset_s: float
    real: Track  # (1, samples, robots)
    sim: Track  # (N, samples, robots)
    sim_runs: np.ndarray  # (N,) the ensemble's run labels

    @property
    def step_s(self) -> float:
        """The grid step (s)."""
        return float(self.t_s[1] - self.t_s[0])


def check_table(table: pd.DataFrame, name: str) -> None:
    """Refuse a table without the trajectory columns or without rows."""
    missing = [c for c in REQUIRED_COLUMNS if c not in table.columns]
    if missing:
        raise MatchError(f"{name}: missing column(s) {missing} (need {list(REQUIRED_COLUMNS)})")
    if table.empty:
        raise MatchError(f"{name}: no rows")


def to_cube(table: pd.DataFrame, uids: np.ndarray) -> Cube:
    """Arrays (runs, samples, robots) from a trajectory table; cells without a row are NaN."""
    run_index, runs = pd.factorize(table["run"].to_numpy(), sort=True)
    t_index, times = pd.factorize(table["t_s"].to_numpy(dtype=float), sort=True)
    robot = np.searchsorted(uids, table["uid"].to_numpy())
    shape = (len(runs), len(times), len(uids))
    cube = {}
    for column in ("x_mm", "y_mm", "theta_rad"):
        values = np.full(shape, np.nan)
        values[run_index, t_index, robot] = table[column].to_numpy(dtype=float)
        cube[column] = values
    state = np.full(shape, UNKNOWN_STATE, dtype=np.int16)
    if "state" in table.columns:
        state[run_index, t_index, robot] = table["state"].fillna(UNKNOWN_STATE).to_numpy(np.int16)
    return Cube(t_s=np.asarray(times, dtype=float), runs=np.asarray(runs), state=state, **cube)


def resample(cube: Cube, grid: np.ndarray, max_gap_s: float) -> Track:
    """The cube's poses at the grid times, linear between the nearest known samples that lie
    at most ``max_gap_s`` apart (heading through its unit vector); state held from the left."""
    known = ~(np.isnan(cube.x_mm) | np.isnan(cube.y_mm) | np.isnan(cube.theta_rad))
    left, right = _neighbours(cube.t_s, known, grid)
    if left.ndim == 1 and np.array_equal(left, right):  # the grid is made of sample times
        return Track(
            cube.x_mm[:, left], cube.y_mm[:, left], cube.theta_rad[:, left], cube.state[:, left]
        )
    t = cube.t_s
    span = t[right] - t[left]
    at_grid = grid if left.ndim == 1 else grid[None, :, None]
    weight = np.divide(at_grid - t[left], span, out=np.zeros(span.shape), where=span > 0)
    ok = span <= max_gap_s
    if left.ndim == 1:
        weight, ok = weight[None, :, None], ok[None, :, None]

    def at(values: np.ndarray) -> np.ndarray:
        a, b = _gather(values, left), _gather(values, right)
        return np.where(ok, a + weight * (b - a), np.nan)

    x = at(cube.x_mm)
    heading = np.arctan2(at(np.sin(cube.theta_rad)), at(np.cos(cube.theta_rad)))
    state = np.where(np.isnan(x), UNKNOWN_STATE, _gather(cube.state, left)).astype(np.int16)
    return Track(x_mm=x, y_mm=at(cube.y_mm), theta_rad=heading, state=state)


def _gather(values: np.ndarray, index: np.ndarray) -> np.ndarray:
    """values (runs, samples, robots) at sample indices (samples,) or (runs, samples, robots)."""
    return values[:, index] if index.ndim == 1 else np.take_along_axis(values, index, axis=1)


def _neighbours(
    t: np.ndarray, known: np.ndarray, grid: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """For each grid time, the last known sample at or before it and the first at or after it:
    (samples,) index arrays when every pose is known, else (runs, samples, robots). A grid
    time with no known sample on a side gets an unknown one (index 0 or the last), so its
    value comes out NaN."""
    samples = len(t)
    before = np.searchsorted(t, grid, side="right") - 1
    after = np.searchsorted(t, grid, side="left")
    if known.all():  # the grid lies inside the samples' span (common_grid)
        return np.clip(before, 0, samples - 1), np.clip(after, 0, samples - 1)
    index = np.arange(samples, dtype=np.int32)[None, :, None]
    last = np.maximum.accumulate(np.where(known, index, -1), axis=1)
    first = np.minimum.accumulate(np.where(known, index, samples)[:, ::-1], axis=1)[:, ::-1]
    left = np.where((before >= 0)[None, :, None], last[:, np.clip(before, 0, samples - 1)], -1)
    right = np.where(
        (after < samples)[None, :, None], first[:, np.clip(after, 0, samples - 1)], samples
    )
    missing = (left < 0) | (right >= samples)
    return np.where(missing, 0, left), np.where(missing, samples - 1, right)


def median_step(times: np.ndarray, name: str) -> float:
    """The median interval between a run's sample times (s)."""
    steps = np.diff(times)
    steps = steps[steps > 0]
    if steps.size == 0:
        raise MatchError(f"{name}: fewer than two sample times; nothing to compare over time")
    return float(np.median(steps))


def is_regular(times: np.ndarray) -> bool:
    """Whether sample times are evenly spaced (to a microsecond)."""
    steps = np.diff(times)
    return steps.size > 0 and float(np.ptp(steps)) < 1e-6


def common_grid(real: Cube, sim: Cube, offset_s: float, step_s: float | None) -> np.ndarray:
    """Grid times (s) inside the span both runs cover. With no step given, the ensemble's own
    sample times thinned to about the real run's sample interval when they are evenly spaced
    (the simulated poses are then exact), else steps of the real run's median interval."""
    real_t = real.t_s - offset_s
    start, end = max(real_t[0], sim.t_s[0]), min(real_t[-1], sim.t_s[-1])
    if end <= start:
        raise MatchError(
            f"the real run ({real.t_s[0]:.2f}..{real.t_s[-1]:.2f} s, offset {offset_s:g} s) and "
            f"the ensemble ({sim.t_s[0]:.2f}..{sim.t_s[-1]:.2f} s) share no time"
        )
    if step_s is None and is_regular(sim.t_s):
        stride = max(
            1, int(round(median_step(real.t_s, "real run") / median_step(sim.t_s, "ensemble")))
        )
        inside = sim.t_s[(sim.t_s >= start - 1e-9) & (sim.t_s <= end + 1e-9)]
        grid = inside[::stride]
    else:
        step = step_s if step_s is not None else median_step(real.t_s, "real run")
        grid = start + step * np.arange(int(np.floor((end - start) / step + 1e-9)) + 1)
    if len(grid) < 2:
        raise MatchError(f"the runs share {end - start:.3f} s, less than one grid step")
    return grid


def align(
    real: pd.DataFrame,
    ensemble: pd.DataFrame,
    offset_s: float = 0.0,
    step_s: float | None = None,
    max_gap_s: float = 2.0,
) -> Aligned:
    """The real run and the ensemble on one grid (``common_grid`` says which)."""
    check_table(real, "real run")
    check_table(ensemble, "ensemble")
    real_runs = np.unique(real["run"].to_numpy())
    if len(real_runs) != 1:
        raise MatchError(f"real run: expected one run, got runs {real_runs.tolist()}")
    uids = np.unique(real["uid"].to_numpy())
    sim_uids = np.unique(ensemble["uid"].to_numpy())
    if not np.array_equal(uids, sim_uids):
        only = [
            f"uid(s) {np.setdiff1d(a, b).tolist()} only in the {name}"
            for a, b, name in ((uids, sim_uids, "real run"), (sim_uids, uids, "ensemble"))
            if np.setdiff1d(a, b).size
        ]
        raise MatchError("the real run and the ensemble hold different robots: " + ", ".join(only))
    real_cube = to_cube(real, uids)
    sim_cube = to_cube(ensemble, uids)
    grid = common_grid(real_cube, sim_cube, offset_s, step_s)
    shifted = Cube(**{**real_cube.__dict__, "t_s": real_cube.t_s - offset_s})
    return Aligned(
        t_s=grid,
        uid=uids,
        offset_s=float(offset_s),
        real=resample(shifted, grid, max_gap_s),
        sim=resample(sim_cube, grid, max_gap_s),
        sim_runs=sim_cube.runs,
    )


def thinned(samples: int, at_most: int) -> np.ndarray:
    """Indices of at most ``at_most`` evenly strided samples, the first one included."""
    stride = max(1, int(np.ceil(samples / max(at_most, 1))))
    return np.arange(0, samples, stride)

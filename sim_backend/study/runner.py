"""Running the study: each algorithm x condition in chunks of runs, sampled 101 times.

Every run is seeded by (seed, global run index), so the same runs come out whatever the
chunk size or the executor that runs the chunks (this process, local processes, Ray), and the
same initial swarm meets every algorithm and condition. A stop request (the caller's
``stop()``, e.g. a first Ctrl-C) is honoured between samples: the finished chunks are kept,
the unfinished ones dropped. With a part store each finished chunk is written as it arrives
and a study run again computes only the chunks missing.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from sim_backend.controllers.interface import Controller
from sim_backend.controllers.pvm import PVMConfig, PVMController
from sim_backend.executors.base import Executor, Report, ShouldStop
from sim_backend.executors.chunks import ChunkWork, run_chunks
from sim_backend.executors.parts import PartStore
from sim_backend.study.config import NEAR_MIN_MM, Condition, StudyConfig
from sim_backend.study.summary import KEYS
from sim_backend.world.config import TICKS_PER_SECOND, WorldConfig
from sim_backend.world.light import rastrigin_minima
from sim_backend.world.rules import apply_preset
from sim_backend.world.world import World


def world_config(study: StudyConfig, condition: Condition) -> WorldConfig:
    """The world of one condition of the study: ``study.world`` under ``study.preset`` (its
    rule set and motion figures; None: the world's own) with the study's robots, seed and
    field and the condition's distance noise and message success."""
    world = study.world if study.preset is None else apply_preset(study.world, study.preset)
    comms = world.comms.model_copy(
        update=dict(msg_success=condition.msg_success, distance_noise_mm=condition.distance_noise)
    )
    light = world.light.model_copy(update=dict(field=study.field))
    return world.model_copy(
        update=dict(robots=study.robots, seed=study.seed, comms=comms, light=light)
    )


def sample_ticks(study: StudyConfig) -> np.ndarray:
    """The ticks at which the swarm is sampled: the start, then evenly to the end (each tick
    once: a study shorter than its samples has fewer)."""
    total = int(round(study.duration * TICKS_PER_SECOND))
    return np.unique(np.rint(np.linspace(0, total, study.samples)).astype(np.int64))


def field_minima(field: str, world: World | None = None) -> np.ndarray:
    """The field's minima (mm) now, global first: Rastrigin's nine, else the world's field's
    (a moving or changing field's active events where they are now; none if none is)."""
    if field == "rastrigin":
        return rastrigin_minima()
    return np.zeros((1, 2)) if world is None else world.field.minima(world.t_s)


@dataclass(frozen=True)
class ChunkResult:
    """Per-robot final results and per-run samples of one chunk of runs."""

    runs: pd.DataFrame
    samples: pd.DataFrame


def entry_label(entry: str) -> str:
    """How an entry appears in the results: an algorithm's name, a C program's file name."""
    return Path(entry).name if entry.endswith(".c") else entry


def controller_for(study: StudyConfig, entry: str) -> Controller:
    """The controller of one entry: a vectorised algorithm, or a C program in the native
    runtime (a thesis controller's source with the study's options and its success rule)."""
    w_momentum, w_cognitive, w_social = study.rw_weights
    options = dict(
        transmitters=study.transmitters,
        classify=study.classify,
        count=study.count,
        w_momentum=w_momentum,
        w_cognitive=w_cognitive,
        w_social=w_social,
    )
    if not entry.endswith(".c"):
        return PVMController(PVMConfig(algorithm=entry, **options))
    from sim_backend.native import NativeController
    from sim_backend.native.thesis import SOURCES, native_pvm_controller
    from sim_backend.programs.builds import FIRMWARE

    path = Path(entry).resolve()
    for algorithm, file in SOURCES.items():
        if path == (FIRMWARE / file).resolve():
            return native_pvm_controller(algorithm=algorithm, **options)
    return NativeController(path)


def run_chunk(
    study: StudyConfig,
    algorithm: str,
    condition: Condition,
    first_run: int,
    runs: int,
    progress: Callable[[int], None] | None = None,
    stop: Callable[[], bool] | None = None,
) -> ChunkResult | None:
    """Runs first_run .. first_run+runs-1 of one entry (algorithm or C program) and condition;
    None if ``stop()`` turned true between two samples (the unfinished chunk is dropped)."""
    world = World(world_config(study, condition), runs=runs, first_run=first_run)
    controller = controller_for(study, algorithm)
    world.attach(controller)
    ticks = sample_ticks(study)
    best = np.empty((runs, ticks.size))
    mean = np.empty((runs, ticks.size))
    succeeded = np.empty((runs, ticks.size), np.int64)
    for k, tick in enumerate(ticks):
        if stop is not None and stop():
            return None
        if tick > world.tick:
            world.run(int(tick - world.tick))
            if progress is not None:
                progress(runs * world.robots * int(ticks[k] - ticks[k - 1]))
        truth = world.true_light()
        best[:, k] = truth.min(axis=1)
        mean[:, k] = truth.mean(axis=1)
        succeeded[:, k] = _declared(controller, world)[0].sum(axis=1)
    label = entry_label(algorithm)
    return ChunkResult(
        runs=_final_rows(study, label, condition, world, controller, first_run),
        samples=_sample_rows(label, condition, first_run, ticks, best, mean, succeeded),
    )


def _declared(controller: Controller, world: World) -> tuple[np.ndarray, np.ndarray]:
    """Declared success and its tick per robot (none for a program that declares none)."""
    declared = controller.success()
    if declared is None:
        shape = (world.runs, world.robots)
        return np.zeros(shape, bool), np.full(shape, -1, np.int64)
    return declared


def _labels(frame: pd.DataFrame, algorithm: str, condition: Condition) -> pd.DataFrame:
    frame.insert(0, "msg_success", condition.msg_success)
    frame.insert(0, "distance_noise", condition.distance_noise)
    frame.insert(0, "algorithm", algorithm)
    return frame


def _final_rows(study, algorithm, condition, world, controller, first_run) -> pd.DataFrame:
    """One row per run and robot: final pose, declared success and when, nearest minimum
    (of a moving or changing field: the nearest event active at the end, where it is then)."""
    runs, n = world.runs, world.robots
    success, success_tick = _declared(controller, world)
    minima = field_minima(study.field, world)
    dx = world.x[..., None] - minima[:, 0]
    dy = world.y[..., None] - minima[:, 1]
    dist = np.hypot(dx, dy)
    if not minima.size:  # no event active at the end: no robot is near one
        dist = np.full((runs, n, 1), np.inf)
    nearest = dist.argmin(axis=-1)
    nearest_dist = np.take_along_axis(dist, nearest[..., None], axis=-1)[..., 0]
    frame = pd.DataFrame(
        {
            "run": np.repeat(np.arange(first_run, first_run + runs), n),
            "uid": world.uid.ravel(),
            "x_mm": world.x.ravel(),
            "y_mm": world.y.ravel(),
            "theta_rad": world.th.ravel(),
            "true_light": world.true_light().ravel(),
            "success": success.ravel(),
            "success_t_s": np.where(success, success_tick / TICKS_PER_SECOND, np.nan).ravel(),
            "nearest_min": nearest.ravel(),
            "nearest_min_mm": nearest_dist.ravel(),
            "global_min_mm": (nearest_dist if world.field.timed else dist[..., 0]).ravel(),
            "near_nearest_min": (nearest_dist <= NEAR_MIN_MM).ravel(),
        }
    )
    return _labels(frame, algorithm, condition)


def _sample_rows(algorithm, condition, first_run, ticks, best, mean, succeeded) -> pd.DataFrame:
    """One row per run and sample: the swarm's best and mean true field, successes so far."""
    runs, samples = best.shape
    frame = pd.DataFrame(
        {
            "run": np.repeat(np.arange(first_run, first_run + runs), samples),
            "sample": np.tile(np.arange(samples), runs),
            "tick": np.tile(ticks, runs),
            "t_s": np.tile(ticks / TICKS_PER_SECOND, runs),
            "best": best.ravel(),
            "mean": mean.ravel(),
            "successes": succeeded.ravel(),
        }
    )
    return _labels(frame, algorithm, condition)


@dataclass(frozen=True)
class StudyResult:
    """Everything the study produced (possibly partial when interrupted)."""

    runs: pd.DataFrame
    samples: pd.DataFrame
    complete: bool
    runs_total: int  # runs the study asked for: algorithms x conditions x runs

    @property
    def runs_finished(self) -> int:
        """Runs that finished (each algorithm x condition x run index counted once)."""
        return int(self.runs.groupby(KEYS)["run"].nunique().sum())


RESULT_TABLES = ("runs", "samples")  # the tables of one chunk (one Parquet part each)


@dataclass(frozen=True)
class Chunk:
    """Runs ``first_run`` .. ``first_run + runs - 1`` of one entry (an algorithm or a C
    program's path) and condition."""

    entry: str
    condition: Condition
    first_run: int
    runs: int

    @property
    def key(self) -> str:
        """The chunk's name in a study folder, e.g. ``cpvm_noise10_success0.8_runs25-49``."""
        c = self.condition
        last = self.first_run + self.runs - 1
        return (
            f"{self.entry}_noise{c.distance_noise:g}_success{c.msg_success:g}"
            f"_runs{self.first_run}-{last}"
        )


def study_chunks(study: StudyConfig) -> list[Chunk]:
    """Every chunk of the study, in output order (algorithm, condition, runs)."""
    return [
        Chunk(entry, condition, first, min(study.chunk_runs, study.runs - first))
        for entry in study.entries
        for condition in study.conditions
        for first in range(0, study.runs, study.chunk_runs)
    ]


def chunk_work(study: StudyConfig, store: PartStore | None = None) -> list[ChunkWork]:
    """The study's chunks as work for an executor (sized in robot-ticks), kept in ``store``."""
    per_run = study.robots * int(sample_ticks(study)[-1])
    return [
        ChunkWork(key=chunk.key, item=(study, chunk), work=chunk.runs * per_run, store=store)
        for chunk in study_chunks(study)
    ]


def chunk_tables(
    item: tuple[StudyConfig, Chunk], report: Report, should_stop: ShouldStop
) -> dict[str, pd.DataFrame] | None:
    """One chunk as an executor task: its runs and samples tables (None if stopped)."""
    study, chunk = item
    result = run_chunk(
        study, chunk.entry, chunk.condition, chunk.first_run, chunk.runs, report, should_stop
    )
    return None if result is None else {"runs": result.runs, "samples": result.samples}


def run_study(
    study: StudyConfig,
    progress: Callable[[int], None] | None = None,
    stop: Callable[[], bool] | None = None,
    *,
    executor: Executor | None = None,
    store: PartStore | None = None,
) -> StudyResult | None:
    """Every algorithm x condition, in chunks, on ``executor`` (default: this process); with a
    ``store``, only the chunks not in it, each written there as it finishes. When ``stop()``
    turns true the study ends and keeps the finished chunks (None when none had finished)."""
    tables = run_chunks(chunk_tables, chunk_work(study, store), executor, progress, stop)
    finished = [chunk for chunk in tables if chunk is not None]
    if not finished:
        return None
    return StudyResult(
        runs=pd.concat([chunk["runs"] for chunk in finished], ignore_index=True),
        samples=pd.concat([chunk["samples"] for chunk in finished], ignore_index=True),
        complete=len(finished) == len(tables),
        runs_total=len(study.entries) * len(study.conditions) * study.runs,
    )


def finished_robot_ticks(study: StudyConfig, store: PartStore) -> int:
    """The robot-ticks of the chunks already in ``store`` (a resumed study's head start)."""
    return sum(work.work for work in chunk_work(study, store) if store.has(work.key))


def finished_runs(study: StudyConfig, store: PartStore) -> int:
    """The runs of the chunks in ``store`` (each algorithm x condition x run index once)."""
    return sum(chunk.runs for chunk in study_chunks(study) if store.has(chunk.key))


def total_robot_ticks(study: StudyConfig) -> int:
    """The study's size in robot-ticks (for progress bars)."""
    return (
        len(study.entries)
        * len(study.conditions)
        * study.runs
        * study.robots
        * int(sample_ticks(study)[-1])
    )

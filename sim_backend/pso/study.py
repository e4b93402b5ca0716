"""Running the particle study: scenarios, seeded chunks of runs, and their per-run results.

Each scenario (function x algorithm x noise level) is split into fixed-size chunks of runs;
chunk k of a scenario always draws from the same seed (derived from the study seed and the
scenario's names), and a chunk is always simulated at full size, so results do not depend on
how many runs, which other scenarios or which executor (processes, Ray) a study uses.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from sim_backend.executors.base import Executor, Report, ShouldStop
from sim_backend.executors.local import LocalExecutor
from sim_backend.pso.canonical import run_pso
from sim_backend.pso.config import StudyConfig
from sim_backend.pso.functions import Problem, make_problem
from sim_backend.pso.metrics import RunMetrics, run_metrics
from sim_backend.pso.neighbourhood import run_npso

RUNNERS = {"pso": run_pso, "npso": run_npso}


@dataclass(frozen=True)
class Scenario:
    """One cell of the study: a function, an algorithm and a noise level."""

    function: str
    algorithm: str
    noise: float


@dataclass(frozen=True)
class ChunkResult:
    """The runs of one chunk of one scenario, with their metrics."""

    scenario: Scenario
    chunk: int
    first_run: int
    final_best: np.ndarray  # (runs, d) search units
    progression: np.ndarray  # (runs, iterations + 1) true fitness of the reported best
    metrics: RunMetrics
    evaluations: int


def scenarios(config: StudyConfig) -> list[Scenario]:
    """Every scenario of a study, in output order (function, algorithm, noise)."""
    return [
        Scenario(function, algorithm, float(noise))
        for function in config.functions
        for algorithm in config.algorithms
        for noise in config.noise[function]
    ]


def chunk_count(config: StudyConfig) -> int:
    """Number of chunks each scenario's runs fall into."""
    return -(-config.runs // config.chunk_runs)


def chunk_seed(config: StudyConfig, scenario: Scenario, chunk: int) -> np.random.SeedSequence:
    """The seed of one chunk: a function of the study seed, the scenario's names and the chunk."""
    key = f"{scenario.function}/{scenario.algorithm}/{scenario.noise!r}".encode()
    return np.random.SeedSequence([config.seed, zlib.crc32(key), chunk])


def problem_for(config: StudyConfig, function: str) -> Problem:
    """The problem a study uses for one function."""
    return make_problem(function, config.setting, dims=config.dims)  # type: ignore[arg-type]


def run_chunk(config: StudyConfig, scenario: Scenario, chunk: int) -> ChunkResult:
    """Simulate one full-size chunk of a scenario and keep the runs the study asked for."""
    problem = problem_for(config, scenario.function)
    rng = np.random.default_rng(chunk_seed(config, scenario, chunk))
    trace = RUNNERS[scenario.algorithm](
        problem, config.swarm_params(scenario.noise), config.chunk_runs, rng
    )
    first_run = chunk * config.chunk_runs
    keep = min(config.chunk_runs, config.runs - first_run)
    final_best, progression = trace.final_best[:keep], trace.progression[:keep]
    return ChunkResult(
        scenario=scenario,
        chunk=chunk,
        first_run=first_run,
        final_best=final_best,
        progression=progression,
        metrics=run_metrics(problem, final_best),
        evaluations=trace.evaluations * keep // config.chunk_runs,
    )


def study_items(config: StudyConfig) -> list[tuple[StudyConfig, Scenario, int]]:
    """(config, scenario, chunk) of every chunk of the study, in study order."""
    return [(config, s, k) for s in scenarios(config) for k in range(chunk_count(config))]


def chunk_task(
    item: tuple[StudyConfig, Scenario, int], report: Report, should_stop: ShouldStop
) -> ChunkResult:
    """One chunk as an executor task; reports the runs it kept."""
    config, scenario, chunk = item
    result = run_chunk(config, scenario, chunk)
    report(len(result.final_best))
    return result


def iter_study(
    config: StudyConfig,
    executor: Executor | None = None,
    progress: Callable[[int], None] | None = None,
    stop: ShouldStop | None = None,
) -> Iterator[ChunkResult]:
    """Every chunk of every scenario on ``executor`` (default: this process, in study order),
    as each finishes; ``progress`` is told the runs each one kept.

    Any executor gives the same chunks. Stopping the iteration early (or ``stop()``) keeps the
    chunks already yielded.
    """
    runner = executor or LocalExecutor()
    for _, result in runner.run(chunk_task, study_items(config), progress, stop):
        yield result

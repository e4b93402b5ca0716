"""The fit of a real run: its robots' motion from the tracks, then sequential ABC on the batched
ensemble for the parameters the tracks cannot show directly (``priors.PARAMETERS``).

``fit_real_run(spec, real, registry, ...)`` is a pure function of its inputs and ``seed``:
every random draw (the ABC's, the bootstrap's, every batch's world) comes from it. Robots
with a lab profile move as measured; the others' straight speed and pivot rates are the real
run's own (``tracks``), so the ABC compares like with like. ``fitted_spec`` is the spec with
the posterior's estimates in ``[sim]``, the measured motion in ``sim.robot_motion`` and the
lab's profiles in ``sim.profiles``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sim_backend.programs import ProgramRegistry
from station.procedures.fitting.abc import AbcResult, abc_pmc, weighted_quantiles
from station.procedures.fitting.simulator import Batch, simulate_batch
from station.procedures.fitting.summaries import statistics
from station.procedures.fitting.tracks import KEYS, TrackMotion, measure_tracks
from station.procedures.matching import MatchContext, MatchSettings
from station.procedures.matching.align import Aligned, align
from station.procedures.trials.ensemble import (
    StartPoses,
    sample_ticks,
    simulator_bundle,
    start_poses,
    success_state,
)
from station.procedures.trials.field import light_field, minimum_point
from station.procedures.trials.match import RealRun, compared_table
from station.procedures.trials.profiles import LabProfiles
from station.procedures.trials.spec import RobotMotionSpec, TrialSpec

INTERVAL = (0.05, 0.5, 0.95)  # the 90% credible interval and the estimate (median)
MOTION_LIMITS = {"speed_mm_s": 100.0, "left_deg_s": 360.0, "right_deg_s": 360.0}


@dataclass(frozen=True)
class Estimate:
    """One parameter's posterior: median and 90% credible interval."""

    estimate: float
    low: float
    high: float


@dataclass(frozen=True)
class FitResult:
    """What a fit found: the ABC's posterior and its estimates (by ``[sim]`` key), the tracks'
    motion of every robot and the robots it was given to (not profiled), the fitted spec."""

    abc: AbcResult
    estimates: dict[str, Estimate]
    motion: TrackMotion
    motion_uids: tuple[int, ...]
    fitted_spec: TrialSpec
    start: StartPoses
    seed: int


def batch_seed(seed: int, generation: int) -> int:
    """The world seed of a generation's batch."""
    return (seed + 1) * 1009 + generation


def robot_motion(motion: TrackMotion, uids: set[int]) -> dict[int, RobotMotionSpec]:
    """The measured motion of robots ``uids``: each figure the tracks give (within bounds)."""
    out = {}
    for row, uid in enumerate(motion.uid.tolist()):
        if uid not in uids:
            continue
        values = {
            key: round(float(value), 4)
            for key, value in zip(KEYS, motion.rate[row], strict=True)
            if np.isfinite(value) and 0 < value <= MOTION_LIMITS[key]
        }
        if values:
            out[int(uid)] = RobotMotionSpec(**values)
    return out


def fit_context(spec: TrialSpec, declared: int | None) -> MatchContext:
    """What the summaries need of the trial: its field's minimum and the success rule."""
    field = light_field(spec.field, spec.arena)
    return MatchContext(
        field=field.values,
        minimum_mm=minimum_point(field),
        success_radius_mm=spec.success.radius_mm,
        assumed_speed_mm_s=0.0,
        assumed_pivot_deg_s=0.0,
        success_state=declared,
        arena_mm=(spec.arena.width_mm, spec.arena.height_mm),
    )


def fit_real_run(
    spec: TrialSpec,
    real: RealRun,
    registry: ProgramRegistry,
    *,
    budget: int,
    seed: int,
    profiles: LabProfiles | None = None,
    settings: MatchSettings | None = None,
    progress: Callable[[float], None] | None = None,
    stop: Callable[[], bool] | None = None,
) -> FitResult:
    """Fit the simulator to ``real`` with ``budget`` simulated runs; ``progress(runs)`` hears
    of every simulated run's progress (runs done, fractional); ``stop()`` true ends it with
    KeyboardInterrupt."""
    settings = settings or MatchSettings()
    rng = np.random.default_rng([seed, 0xF17])
    start = start_poses(real.table, spec.arena)
    table = compared_table(real)
    table = table[table["uid"].isin(start.uid)]
    t_s = real.table["t_s"].to_numpy()
    end_t_s = float(t_s.max())
    alone = align(table, table, 0.0, settings.step_s, settings.max_gap_s)
    motion = measure_tracks(alone, settings, rng)
    profiled = set(profiles.robots) if profiles else set()
    unprofiled = set(start.uid.tolist()) - profiled
    measured = robot_motion(motion, unprofiled)
    sim = spec.sim.model_copy(update={"robot_motion": {**spec.sim.robot_motion, **measured}})
    base = spec.model_copy(update={"sim": sim})
    controller = simulator_bundle(spec, registry).make_controller(**spec.sim.controller)
    names = tuple(getattr(controller, "state_names", ()))
    context = fit_context(spec, None if real.from_camera else success_state(names))
    batch = Batch(
        base, start, registry, profiles.robots if profiles else None, end_t_s,
        sample_ticks(spec, t_s),
    )  # fmt: skip
    grid: list[Aligned] = []  # generation 0's alignment: the grid the real run is measured on
    done = [0.0]

    def simulate(theta: np.ndarray, generation: int) -> np.ndarray:
        runs = len(theta)

        def tick(sim_t_s: float) -> None:
            if progress is not None:
                progress(done[0] + runs * min(1.0, sim_t_s / end_t_s))

        ensemble = simulate_batch(batch, theta, batch_seed(seed, generation), tick, stop)
        done[0] += runs
        aligned = align(table, ensemble, 0.0, settings.step_s, settings.max_gap_s)
        if generation == 0:
            grid.append(aligned)
        return statistics(aligned, aligned.sim, context, settings)

    def observed() -> np.ndarray:
        return statistics(grid[0], grid[0].real, context, settings)[0]

    result = abc_pmc(simulate, observed, budget, rng)
    estimates = {}
    for k, parameter in enumerate(result.parameters):
        low, mid, high = weighted_quantiles(result.particles[:, k], result.weights, INTERVAL)
        estimates[parameter.key] = Estimate(float(mid), float(low), float(high))
    fitted = {key: round(e.estimate, 4) for key, e in estimates.items()}
    lab = {"profiles": profiles.lab.resolve().as_posix()} if profiles else {}
    fitted_spec = base.model_copy(update={"sim": base.sim.model_copy(update={**fitted, **lab})})
    return FitResult(result, estimates, motion, tuple(sorted(measured)), fitted_spec, start, seed)

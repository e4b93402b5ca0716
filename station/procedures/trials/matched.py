"""The matched trial, one workflow for every front end (``trial match``, the panel, the demo).

``check_matched_trial`` refuses, before any work, a spec the real run or the simulator cannot
run. ``run_matched_trial`` clears an earlier match from the folder, records the real run on
the backend into ``out/real`` (the poses at RUN included), tells the front end it is over
(``real_done``: the place to let go of the swarm), then simulates the trial from the robots'
first tracked poses and compares (``match_recorded``). ``match_kept_run`` does the second
half for a real run kept on disk (``read_kept_run``), touching no swarm.

A front end hears of it through ``MatchedHooks`` and stops it with ``hooks.stop``: during the
real run the robots are paused and what was recorded is kept; during the simulated runs the
real run is kept and nothing of the comparison is written. The result says which phase a
stop (or a real run ended by an error) left it in.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, InstanceOf

from sim_backend.programs import ProgramRegistry
from station.backend import Backend
from station.procedures.trials.ensemble import simulator_bundle
from station.procedures.trials.match import (
    REAL_DIR,
    MatchOutcome,
    RealRun,
    clear_match_files,
    find_real_run,
    keep_real_run,
    match_real_run,
    read_real_run,
    spec_differences,
)
from station.procedures.trials.profiles import LabProfiles
from station.procedures.trials.runner import (
    TrialResult,
    TrialSample,
    check_trial_inputs,
    run_trial,
)
from station.procedures.trials.spec import TrialSpec

REAL_PHASE = "real"
SIMULATING_PHASE = "simulating"
MIN_RUNS = 2  # the ensemble's baseline compares simulated runs with each other


class MatchedSettings(BaseModel):
    """How a real run is matched: simulated runs, how much later the real run started than
    its RUN says (s), and the robots as a lab's calibration measured them (None: the preset)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    runs: int = Field(ge=MIN_RUNS)
    offset_s: float = 0.0
    profiles: InstanceOf[LabProfiles] | None = None


@dataclass(frozen=True)
class MatchedHooks:
    """What a front end hears of a matched trial, and how it stops it; every one optional.

    ``phase(name, span_s)``: a phase begins (``REAL_PHASE``, ``SIMULATING_PHASE``) and how
    many lab seconds it covers; ``progress(t_s)``: lab seconds into the phase;
    ``on_sample``: every sample of the real run; ``real_done``: the real run is recorded,
    however it ended; ``notify``: a warning for the user; ``stop()``: true ends the phase
    running (polled between samples)."""

    phase: Callable[[str, float], None] | None = None
    progress: Callable[[float], None] | None = None
    on_sample: Callable[[TrialSample], None] | None = None
    real_done: Callable[[TrialResult], None] | None = None
    notify: Callable[[str], None] | None = None
    stop: Callable[[], bool] | None = None


@dataclass(frozen=True)
class MatchedTrial:
    """How a matched trial ended: its folder, the real run (as run here, and as read back),
    the match (None when it did not get that far) and the phase it was stopped in."""

    out: Path
    trial: TrialResult | None
    real: RealRun | None
    outcome: MatchOutcome | None
    stopped_in: str | None

    @property
    def real_dir(self) -> Path:
        """Where the real run is kept."""
        return self.out / REAL_DIR


def check_matched_trial(spec: TrialSpec, registry: ProgramRegistry) -> None:
    """Refuse, before anything opens or is written, what the spec names and cannot be read
    (program, light map, roster) and a program the simulator cannot run."""
    check_trial_inputs(spec, registry)
    simulator_bundle(spec, registry)


def run_matched_trial(
    backend: Backend,
    spec: TrialSpec,
    out: Path,
    registry: ProgramRegistry,
    settings: MatchedSettings,
    hooks: MatchedHooks | None = None,
) -> MatchedTrial:
    """The real run of ``spec`` on ``backend`` into ``out/real``, then its match into ``out``
    (see the module docstring). The backend is left open: ``hooks.real_done`` may close it."""
    hooks = hooks or MatchedHooks()
    out = Path(out)
    clear_match_files(out)  # no comparison outlives a new real run
    _phase(hooks, REAL_PHASE, spec.duration_s)
    trial = run_trial(
        backend,
        spec,
        out / REAL_DIR,
        registry=registry,
        stop=hooks.stop,
        progress=hooks.progress,
        on_sample=hooks.on_sample,
        poses_at_run=True,
    )
    if hooks.real_done is not None:
        hooks.real_done(trial)
    if trial.interrupted or trial.error is not None:
        return MatchedTrial(out, trial, None, None, REAL_PHASE)
    result = match_recorded(spec, read_real_run(out / REAL_DIR), out, registry, settings, hooks)
    return MatchedTrial(out, trial, result.real, result.outcome, result.stopped_in)


def match_kept_run(
    spec: TrialSpec,
    kept: RealRun,
    out: Path,
    registry: ProgramRegistry,
    settings: MatchedSettings,
    hooks: MatchedHooks | None = None,
    *,
    spec_name: str = "the spec",
) -> MatchedTrial:
    """The match of a kept real run (``read_kept_run``), copied into ``out/real`` first;
    ``hooks.notify`` is warned when ``spec_name`` differs from the spec it ran in."""
    hooks = hooks or MatchedHooks()
    real = keep_real_run(kept, Path(out))
    differs = spec_differences(spec, real)
    if differs and hooks.notify is not None:
        hooks.notify(
            f"warning: {spec_name} differs from the spec the kept run ran in: {', '.join(differs)}"
        )
    return match_recorded(spec, real, Path(out), registry, settings, hooks)


def read_kept_run(folder: Path, option: str = "--real-from") -> RealRun:
    """A kept real run: a trial run's folder or a match's (an error naming ``option``)."""
    return read_real_run(find_real_run(folder, option))


def match_recorded(
    spec: TrialSpec,
    real: RealRun,
    out: Path,
    registry: ProgramRegistry,
    settings: MatchedSettings,
    hooks: MatchedHooks | None = None,
) -> MatchedTrial:
    """The simulated runs of a recorded real run and their comparison, written into ``out``;
    a stop (or a second Ctrl-C) during the simulated runs keeps the real run only."""
    hooks = hooks or MatchedHooks()
    span_s = max(0.0, float(real.table["t_s"].max()) - settings.offset_s)
    _phase(hooks, SIMULATING_PHASE, span_s)
    try:
        outcome = match_real_run(
            spec,
            real,
            out,
            runs=settings.runs,
            registry=registry,
            offset_s=settings.offset_s,
            profiles=settings.profiles,
            stop=hooks.stop,
            progress=hooks.progress,
        )
    except KeyboardInterrupt:  # the ensemble's way of saying it was stopped
        return MatchedTrial(Path(out), None, real, None, SIMULATING_PHASE)
    return MatchedTrial(Path(out), None, real, outcome, None)


def _phase(hooks: MatchedHooks, name: str, span_s: float) -> None:
    if hooks.phase is not None:
        hooks.phase(name, span_s)

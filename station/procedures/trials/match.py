"""Matched trials: a real run of a trial, the same trial simulated N times from its start, compared.

A match folder holds::

    DIR/real/            the real run as ``trial run`` writes it (trajectory.parquet,
                         trial.rrd, summary.json; a run cut off by a crash holds
                         trajectory.segments/ instead of trajectory.parquet)
    DIR/ensemble/trajectory.parquet   the simulated runs (run 0..N-1, the program's states)
    DIR/match.json, DIR/report.md, DIR/figures/*.png, DIR/match.rrd   the comparison

``match_real_run(spec, real, out, runs, registry)`` does everything after the real run: the
ensemble from the robots' first tracked poses (``station.procedures.trials.ensemble``), then
``station.procedures.matching.compare`` and its outputs (``simulate_and_compare`` is the same
without writing anything: ``trial fit``'s headlines). Both runs are judged by the same success rule:
a camera cannot see a program's state, so a real run from a camera (its ``state`` the
tracker's) is compared without declared successes, stillness near the minimum alone; a
"real" run from the simulator keeps its program states and declarations.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ohc_protocol.files import load_json_file
from sim_backend.programs import ProgramRegistry
from station.errors import StationError
from station.procedures.matching import (
    MatchContext,
    MatchFiles,
    MatchResult,
    MatchSettings,
    compare,
    write_outputs,
)
from station.procedures.matching.align import REQUIRED_COLUMNS, UNKNOWN_STATE
from station.procedures.matching.model import ensemble_rates
from station.procedures.trials.ensemble import (
    StartPoses,
    ensemble_world,
    run_ensemble,
    sample_ticks,
    start_poses,
    success_state,
    write_table,
)
from station.procedures.trials.field import light_field, minimum_point
from station.procedures.trials.profiles import LabProfiles
from station.procedures.trials.runner import FINISHED, RECORDING_FILE, SUMMARY_FILE
from station.procedures.trials.spec import TrialSpec
from station.procedures.trials.trajectory import (
    SEGMENTS_DIR,
    TRAJECTORY_FILE,
    join_segments,
    read_trajectory,
    remove_trajectory,
    table_program_states,
    table_state_names,
    trajectory_source,
)
from vision_tracker.tracker import STATE_NAMES as TRACK_STATES

REAL_DIR = "real"
ENSEMBLE_DIR = "ensemble"
MATCH_FILES = ("match.json", "report.md", "match.rrd", f"{ENSEMBLE_DIR}/{TRAJECTORY_FILE}")


class MatchTrialError(StationError):
    """A kept real run that cannot be read, or one that cannot be matched."""


@dataclass(frozen=True)
class RealRun:
    """A real run as kept on disk: its folder, trajectory, state names and summary ({} if none)."""

    folder: Path
    table: pd.DataFrame
    state_names: tuple[str, ...]
    summary: dict[str, Any]
    program_states: tuple[str, ...] = ()  # names of its program_state codes (the camera's)

    @property
    def interrupted(self) -> bool:
        """Whether the run ended early: interrupted, failed, or cut off while still running
        (a crash: its summary never said it ended)."""
        status = self.summary.get("status", FINISHED)
        return bool(self.summary.get("interrupted", False)) or status != FINISHED

    @property
    def from_camera(self) -> bool:
        """Whether its ``state`` column is the tracker's (a camera's run), not a program's."""
        return tuple(self.state_names) in ((), tuple(TRACK_STATES))


@dataclass(frozen=True)
class MatchOutcome:
    """What a match computed and wrote."""

    result: MatchResult
    files: MatchFiles
    start: StartPoses
    ensemble_path: Path
    runs: int


def find_real_run(folder: str | Path, option: str = "--real-from") -> Path:
    """The folder of a kept real run: ``folder`` itself (a trial run's) or its ``real/`` (a
    match's), finished or cut off by a crash (its trajectory segments); an error naming
    ``option`` when neither holds a trajectory."""
    folder = Path(folder)
    for candidate in (folder / REAL_DIR, folder):
        if trajectory_source(candidate) is not None:
            return candidate
    raise MatchTrialError(
        f"{option} {folder}: no {TRAJECTORY_FILE} (nor {SEGMENTS_DIR}) there or in "
        f"{folder / REAL_DIR} (give a trial run's folder or a match's)"
    )


def read_real_run(folder: str | Path) -> RealRun:
    """A kept real run, finished or cut off; an unreadable or empty trajectory is one error
    naming its file."""
    folder = Path(folder)
    path = trajectory_source(folder) or folder / TRAJECTORY_FILE
    try:
        arrow = read_trajectory(folder)
        table, names = arrow.to_pandas(), table_state_names(arrow)
        program_states = table_program_states(arrow)
    except (OSError, ValueError) as error:  # pyarrow's errors are both
        raise MatchTrialError(f"{path}: not a trajectory file ({error})") from None
    missing = [c for c in REQUIRED_COLUMNS if c not in table]
    if missing or table.empty:
        what = f"no column(s) {missing}" if missing else "no rows"
        raise MatchTrialError(f"{path}: {what}; nothing to match")
    summary_path = folder / SUMMARY_FILE
    summary = (
        load_json_file(summary_path, what="trial summary", error=MatchTrialError)
        if summary_path.is_file()
        else {}
    )
    summary = summary if isinstance(summary, dict) else {}
    return RealRun(folder, table, names, summary, program_states)


def keep_real_run(real: RealRun, out: Path) -> RealRun:
    """The real run's files copied into ``out/real`` (unless they are there already); the
    segments of a run cut off by a crash are joined there into its ``trajectory.parquet``."""
    target = out / REAL_DIR
    if target.resolve() == real.folder.resolve():
        return real
    target.mkdir(parents=True, exist_ok=True)
    remove_trajectory(target)
    source = trajectory_source(real.folder)
    if source is not None and source.is_dir():
        shutil.copytree(source, target / SEGMENTS_DIR)
        join_segments(target / SEGMENTS_DIR, target / TRAJECTORY_FILE)
    for name in (TRAJECTORY_FILE, RECORDING_FILE, SUMMARY_FILE):
        if (real.folder / name).is_file():
            shutil.copy2(real.folder / name, target / name)
    return RealRun(target, real.table, real.state_names, real.summary, real.program_states)


def clear_match_files(out: Path) -> None:
    """Remove an earlier match's comparison and ensemble, so none outlives a new real run."""
    for name in MATCH_FILES:
        (out / name).unlink(missing_ok=True)


def compared_table(real: RealRun) -> pd.DataFrame:
    """The real run as the comparison takes it: a camera's run with its states unknown."""
    table = real.table
    if real.from_camera:
        table = table.assign(state=UNKNOWN_STATE)
    return table


def program_state_table(
    real: RealRun, table: pd.DataFrame, state_names: tuple[str, ...]
) -> tuple[pd.DataFrame, tuple[str, ...]] | None:
    """``table`` with its ``state`` the program's as the camera read it (``program_state``),
    in the simulator's codes ``state_names`` (a name the simulator lacks: unknown), and
    those names; None when the real run has no such column or the simulator names none."""
    if "program_state" not in table or not real.program_states or not state_names:
        return None
    codes = np.array(
        [state_names.index(n) if n in state_names else UNKNOWN_STATE for n in real.program_states]
        + [UNKNOWN_STATE],
        np.int16,
    )
    read = table["program_state"].fillna(UNKNOWN_STATE).to_numpy(np.int64)
    read = np.where((read >= 0) & (read < len(real.program_states)), read, -1)
    return table.assign(state=codes[read]), state_names


def spec_differences(spec: TrialSpec, real: RealRun) -> list[str]:
    """The spec's top-level keys that differ from the spec the kept run ran (none if unknown);
    the simulator's options may differ on purpose and are left out."""
    ran = real.summary.get("spec")
    if not isinstance(ran, dict):
        return []
    now = spec.model_dump(mode="json")
    return sorted(key for key in now if key != "sim" and ran.get(key) != now[key])


def match_context(spec: TrialSpec, world, offset_s: float, declared: int | None) -> MatchContext:
    """The comparison's facts: the true field, its minimum, the success radius, what the
    simulator assumed for each robot's motion (its runs' median), the clock offset."""
    speed, pivots = ensemble_rates(world)
    return MatchContext(
        field=world.field.values,
        minimum_mm=minimum_point(light_field(spec.field, spec.arena)),
        success_radius_mm=spec.success.radius_mm,
        assumed_speed_mm_s=speed,
        assumed_pivot_deg_s=pivots,
        offset_s=offset_s,
        success_state=declared,
        arena_mm=(spec.arena.width_mm, spec.arena.height_mm),
    )


def success_settings(spec: TrialSpec, settings: MatchSettings | None) -> MatchSettings:
    """The comparison's settings with success as the trial counted it (``success.still_s``
    and ``still_mm`` of the spec, as in ``summary.json``) unless ``settings`` set them."""
    settings = settings or MatchSettings()
    rule = {"still_s": spec.success.still_s, "still_mm": spec.success.still_mm}
    unset = {key: value for key, value in rule.items() if key not in settings.model_fields_set}
    return settings.model_copy(update=unset)


def motion_model(spec: TrialSpec, start: StartPoses, profiles: LabProfiles | None) -> str:
    """How the simulated robots move, in a line: the preset, or which robots as measured."""
    preset = f"preset {spec.sim.motion_preset!r}"
    tracked = sorted(set(start.uid.tolist()) & set(spec.sim.robot_motion))
    fitted = (
        f"; speeds and pivot rates of uids {tracked} as sim.robot_motion says" if tracked else ""
    )
    if profiles is None:
        return preset + fitted
    measured = sorted(set(start.uid.tolist()) & set(profiles.robots))
    others = sorted(set(start.uid.tolist()) - set(profiles.robots))
    text = f"profiles of lab {profiles.lab.as_posix()} (uids {measured})"
    return text + (f", {preset} for uids {others}" if others else "") + fitted


@dataclass(frozen=True)
class Simulated:
    """A real run's ensemble and their comparison, nothing written yet."""

    result: MatchResult
    start: StartPoses
    ensemble: pd.DataFrame
    state_names: tuple[str, ...]
    declared: int | None


def simulate_and_compare(
    spec: TrialSpec,
    real: RealRun,
    *,
    runs: int,
    registry: ProgramRegistry,
    offset_s: float = 0.0,
    settings: MatchSettings | None = None,
    profiles: LabProfiles | None = None,
    stop: Callable[[], bool] | None = None,
    progress: Callable[[float], None] | None = None,
    written: Callable[[pd.DataFrame, tuple[str, ...]], None] | None = None,
) -> Simulated:
    """Simulate ``runs`` runs of ``spec`` from the real run's start (robots with a profile in
    ``profiles`` as the lab measured them) and compare; ``written(ensemble, state_names)``
    is called once the ensemble is run (a safe point: a stop then raises KeyboardInterrupt)."""
    start = start_poses(real.table, spec.arena)
    world = ensemble_world(spec, start, runs, registry, profiles and profiles.robots)
    end_t_s = float(real.table["t_s"].max())
    if end_t_s - offset_s <= 0:
        raise MatchTrialError(
            f"the real run ends {end_t_s:.2f} s after RUN: nothing to simulate with an "
            f"offset of {offset_s:g} s"
        )
    ensemble = run_ensemble(
        world,
        end_t_s - offset_s,
        sample_ticks(spec, real.table["t_s"].to_numpy()),
        stop=stop,
        progress=progress,
    )
    state_names = tuple(getattr(world.controller, "state_names", ()))
    if written is not None:
        written(ensemble, state_names)
    if stop is not None and stop():  # a safe point: the ensemble is kept, nothing compared
        raise KeyboardInterrupt
    table = compared_table(real)
    table = table[table["uid"].isin(start.uid)]
    declared = None if real.from_camera else success_state(state_names)
    context = match_context(spec, world, offset_s, declared)
    result = compare(
        table,
        ensemble,
        context,
        success_settings(spec, settings),
        program_states=program_state_table(real, table, state_names),
    )
    return Simulated(result, start, ensemble, state_names, declared)


def match_real_run(
    spec: TrialSpec,
    real: RealRun,
    out: Path,
    *,
    runs: int,
    registry: ProgramRegistry,
    offset_s: float = 0.0,
    settings: MatchSettings | None = None,
    profiles: LabProfiles | None = None,
    stop: Callable[[], bool] | None = None,
    progress: Callable[[float], None] | None = None,
) -> MatchOutcome:
    """Simulate ``runs`` runs of ``spec`` from the real run's start (robots with a profile in
    ``profiles`` as the lab measured them), compare, write everything into ``out``. ``stop``
    and ``progress`` are those of ``run_ensemble`` (KeyboardInterrupt when stopped, also once
    the ensemble is written; nothing of the comparison is written then)."""
    ensemble_path = out / ENSEMBLE_DIR / TRAJECTORY_FILE

    def write_ensemble(ensemble: pd.DataFrame, state_names: tuple[str, ...]) -> None:
        write_table(ensemble, ensemble_path, state_names)

    simulated = simulate_and_compare(
        spec,
        real,
        runs=runs,
        registry=registry,
        offset_s=offset_s,
        settings=settings,
        profiles=profiles,
        stop=stop,
        progress=progress,
        written=write_ensemble,
    )
    start, result = simulated.start, simulated.result
    trial = {
        "program": spec.program,
        "seed": spec.seed,
        "real_run": (out / REAL_DIR).as_posix(),
        "real_interrupted": real.interrupted,
        "ensemble_runs": runs,
        "ensemble_file": f"{ENSEMBLE_DIR}/{TRAJECTORY_FILE}",
        "motion_model": motion_model(spec, start, profiles),
        "profiled_uids": sorted(set(start.uid.tolist()) & set(profiles.robots if profiles else ())),
        "start_poses_tracked_s": round(start.t_s, 6),
        "start_settled_mm": round(start.settled_mm, 3),
        "robots_never_tracked": list(start.missing),
        "declared_successes_counted": simulated.declared is not None,
    }
    files = write_outputs(
        result, out, recording_id=f"match-{spec.program}-seed{spec.seed}", trial=trial
    )
    return MatchOutcome(result, files, start, ensemble_path, runs)

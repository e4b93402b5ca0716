"""Running a trial on any backend: upload, start, observe, end; trajectory, recording, summary.

``run_trial(backend, spec, out_dir)`` uploads the program if the spec asks, broadcasts the
start commands (RUN among them), observes for the spec's duration (lab seconds from the
first start command), broadcasts the end commands and stops the broadcast. It writes, as it
goes, the trajectory (``station.procedures.trials.trajectory``: a segment file every lab second, joined
into ``trajectory.parquet`` at the end), ``trial.rrd`` (the swarm under ``/sim`` or
``/real``, flushed with every segment) and ``summary.json`` (from the start, updated with
every segment: ``status`` running, then finished, interrupted or failed), so a folder left
by a ``kill -9`` or a power cut holds everything up to the last lab second and says so.

Whatever ends a trial early (Ctrl-C, a vanished port, a dead camera, a full disk, any error)
the robots are paused and the broadcast stopped where the link still works, what was
recorded is kept, and the summary says so (``"interrupted": true`` and the error). Ctrl-C
returns a result with ``interrupted`` set; an error is raised again as a TrialError after
everything is written (a full disk: one saying so, naming the folder).
"""

from __future__ import annotations

import dataclasses
import errno
import json
import math
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ohc_protocol.errors import OHCError
from ohc_protocol.kilolib import TICKS_PER_SECOND
from ohc_protocol.program import Program, load_hex
from sim_backend.errors import SimError
from sim_backend.programs import ProgramBundle, ProgramRegistry, load_registry
from sim_backend.programs.led_states import state_table, states_from_leds
from sim_backend.world.light import LightField
from station.backend import (
    Backend,
    BackendError,
    Observation,
    PoseBatch,
    UploadResult,
    describe_error,
)
from station.errors import StationError
from station.outputs import overwrite_in_place, write_durably
from station.procedures.recording import (
    RecordingError,
    TrialLogger,
    flush_recording,
    open_recording,
    trial_blueprint,
)
from station.procedures.trials.field import BACKGROUND_MM_PER_PX, field_background, light_field
from station.procedures.trials.field import minimum_distance as field_minimum
from station.procedures.trials.spec import TrialSpec
from station.procedures.trials.success import CameraSuccess
from station.procedures.trials.trajectory import (
    TRAJECTORY_FILE,
    TrajectoryWriter,
    batch_state,
    state_names,
    trajectory_source,
)
from vision_tracker.errors import TrackerError
from vision_tracker.roster import Roster

STILL_TRIAL_MM = 5.0  # a trial in which no robot got farther than this from its start is warned of
RECORDING_FILE = "trial.rrd"
SUMMARY_FILE = "summary.json"
# summary.json's "status": a folder still "running" after the station is gone was cut off
RUNNING, FINISHED, INTERRUPTED, FAILED = "running", "finished", "interrupted", "failed"
NO_ROOM_BYTES = 1 << 20  # less free than this when Rerun's writer gave up: a full disk
# Errors that end a trial but are not bugs: the robots are stopped and the data kept.
TRIAL_ERRORS = (BackendError, StationError, OHCError, SimError, TrackerError, OSError)


class TrialError(StationError):
    """A trial ended by an error; its data and summary were kept."""


@dataclass(frozen=True)
class TrialResult:
    """What a trial wrote and how it ended (``summary`` is summary.json's content)."""

    out_dir: Path
    samples: int
    interrupted: bool
    error: str | None
    summary: dict[str, Any]


@dataclass(frozen=True)
class TrialSample:
    """One sample of a running trial, for a live display: trial time (lab s from the first
    start command), robots judged successful so far, and the batch written."""

    t_s: float
    successes: int
    batch: PoseBatch


@dataclass
class _Progress:
    """What the trial has done so far (for the summary, however it ends)."""

    t0: float | None = None
    t_s: float = 0.0
    upload: UploadResult | None = None
    last: PoseBatch | None = None
    interrupted: bool = False
    failed: bool = False
    error: str | None = None
    phase: str = "starting"


def run_trial(
    backend: Backend,
    spec: TrialSpec,
    out_dir: str | Path,
    *,
    registry: ProgramRegistry | None = None,
    run: int = 0,
    stop: Callable[[], bool] | None = None,
    progress: Callable[[float], None] | None = None,
    on_sample: Callable[[TrialSample], None] | None = None,
    poses_at_run: bool = False,
) -> TrialResult:
    """Run ``spec`` on ``backend``, writing into ``out_dir``; see the module docstring.

    ``stop()`` is polled after the upload, every start command and every sample (true: end
    the trial as Ctrl-C would);
    ``progress(t_s)`` gets the trial time of every sample, ``on_sample`` the whole sample.
    ``poses_at_run``: also record one sample just before the first start command (t_s <= 0:
    where the robots were at RUN, where a matched simulation starts them).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    program, bundle = trial_program(spec, registry or load_registry())
    read_states = camera_states(bundle)
    uids = _trial_uids(backend, spec)
    field = light_field(spec.field, spec.arena)
    success = CameraSuccess(uids, field_minimum(field), spec.success, spec.sample_interval_s)
    writer = TrajectoryWriter(out / TRAJECTORY_FILE, run=run)
    state = _Progress()

    def record(status: str, sync: bool = True) -> dict[str, Any]:
        summary = _summary(backend, spec, program, uids, state, writer, success, status)
        _write_summary(out / SUMMARY_FILE, summary, sync)
        return summary

    root = "/sim" if backend.name == "sim" else "/real"
    recording_id = f"{backend.name}-{spec.program}-seed{spec.seed}"
    failure: BaseException | None = None
    try:
        record(RUNNING)  # from the start, the folder says how far the trial got
        with open_recording(
            out / RECORDING_FILE, recording_id=recording_id, blueprint=trial_blueprint(root)
        ) as stream:
            recorder = _Recorder(stream, root, field, spec, uids)

            def flushed() -> None:  # a segment is on the disk: the recording and summary too
                flush_recording(stream, out / RECORDING_FILE)
                record(RUNNING, sync=writer.synced)

            writer.on_flush = flushed
            failure = _guarded(
                backend,
                state,
                lambda: _drive(
                    backend,
                    spec,
                    program,
                    uids,
                    state,
                    (writer, recorder, success),
                    stop,
                    _watchers(progress, on_sample, success),
                    poses_at_run,
                    read_states,
                ),
            )
            writer.on_flush = None
            unjoined = _finish_trajectory(writer, state)  # always: Ctrl-C and errors too
            failure = failure or unjoined
    except (OSError, RecordingError) as error:  # the first summary, or the recording's end
        failure = failure or _failed(state, error)
    status = FAILED if failure is not None else INTERRUPTED if state.interrupted else FINISHED
    try:
        summary = record(status)
    except OSError as error:
        summary = _summary(backend, spec, program, uids, state, writer, success, status)
        failure = failure or _failed(state, error)
    if not state.interrupted and writer.samples > 1 and success.moved_mm.max() < STILL_TRIAL_MM:
        backend.notify(
            f"no robot moved more than {STILL_TRIAL_MM:g} mm during the trial: do the robots "
            f"run {spec.program}? (an image no robot knows leaves them idle)"
        )
    if failure is not None:
        error = _trial_failure(failure, state, writer, out)
        if error is failure:
            raise failure
        raise error from failure
    return TrialResult(out, writer.kept_samples, state.interrupted, state.error, summary)


def _guarded(backend: Backend, state: _Progress, drive: Callable[[], None]) -> BaseException | None:
    """``drive()``; whatever ends it early stops the robots (the safe stop) and is said in
    ``state``. The error that ended it (None: finished, or stopped by Ctrl-C)."""
    try:
        drive()
    except KeyboardInterrupt:
        state.interrupted = True
        state.error = f"interrupted (Ctrl-C) during {state.phase}"
        _safe_stop(backend, "interrupted")
    except BaseException as error:  # every way out stops the robots and keeps the data
        _failed(state, error)
        _safe_stop(backend, f"error: {state.error}")
        return error
    return None


def _finish_trajectory(writer: TrajectoryWriter, state: _Progress) -> BaseException | None:
    """Join the trajectory's segments into its file; the write error, if any (the segments
    are kept then)."""
    try:
        writer.close()
    except OSError as error:
        return _failed(state, error)
    return None


def _failed(state: _Progress, error: BaseException) -> BaseException:
    """Say in ``state`` that ``error`` ended the trial (the first error only); the error."""
    if not state.failed:
        state.failed = state.interrupted = True
        reason = f"{error}" or type(error).__name__
        state.error = f"the disk is full ({reason})" if disk_full(error) else reason
    return error


def disk_full(error: BaseException | None) -> bool:
    """Whether ``error`` (or what caused it) is a full disk or an exhausted quota."""
    while error is not None:
        if isinstance(error, OSError) and error.errno in (errno.ENOSPC, errno.EDQUOT):
            return True
        error = error.__cause__ or error.__context__
    return False


def _trial_failure(
    failure: BaseException, state: _Progress, writer: TrajectoryWriter, out: Path
) -> BaseException:
    """The error a failed trial ends in: one line saying what was kept where (a TrialError)
    for the errors that are not bugs, else ``failure`` itself."""
    source = trajectory_source(out)
    where = "nothing" if source is None else f"{writer.kept_samples} samples "
    where += "" if source is None else f"({writer.kept_t_s:.1f} lab s) in {source}"
    if disk_full(failure) or (isinstance(failure, RecordingError) and _no_room(out)):
        return TrialError(f"the disk is full: nothing more could be written in {out}; kept {where}")
    if isinstance(failure, (*TRIAL_ERRORS, RecordingError)):
        return TrialError(f"{state.error}; the trial stopped during {state.phase}, kept {where}")
    return failure


def _no_room(folder: Path) -> bool:
    """Whether the disk of ``folder`` has (almost) no space left: why Rerun's writer stops."""
    try:
        return shutil.disk_usage(folder).free < NO_ROOM_BYTES
    except OSError:
        return False


def _write_summary(path: Path, summary: dict[str, Any], sync: bool = True) -> None:
    """summary.json, written whole (synced to the disk with ``sync``); on a full disk over
    the blocks of the last one (so that it still says how the trial ended)."""
    data = (json.dumps(summary, indent=2) + "\n").encode()
    try:
        write_durably(path, lambda file: file.write(data), sync=sync)
    except OSError as error:
        if not (disk_full(error) and path.is_file()):
            raise
        overwrite_in_place(path, data)


def trial_program(
    spec: TrialSpec, registry: ProgramRegistry
) -> tuple[Program, ProgramBundle | None]:
    """The spec's program image and its bundle: a registered program, or an Intel-HEX file
    (its bundle found by the image's hash, None when no program has that image)."""
    if spec.program.lower().endswith(".hex"):
        path = Path(spec.program)
        try:
            program = load_hex(path)
        except FileNotFoundError:
            raise TrialError(f"program: no such Intel-HEX file {path}") from None
        return program, registry.by_hash(program.sha256)
    bundle = registry.get(spec.program)
    return bundle.program, bundle


def check_trial_inputs(spec: TrialSpec, registry: ProgramRegistry) -> None:
    """Read what the spec names (its program, light map and roster), so that a bad one is
    refused before anything opens or is written."""
    _, bundle = trial_program(spec, registry)
    if bundle is not None and spec.sim.controller:
        bundle.check_options(spec.sim.controller, "[sim.controller]")
    light_field(spec.field, spec.arena)
    if spec.robots.roster is not None:
        Roster.load(spec.robots.roster)


def _watchers(
    progress: Callable[[float], None] | None,
    on_sample: Callable[[TrialSample], None] | None,
    success: CameraSuccess,
) -> Callable[[float, PoseBatch], None]:
    """One callback per sample for the caller's ``progress`` and ``on_sample``."""

    def watch(t_s: float, batch: PoseBatch) -> None:
        if progress is not None:
            progress(t_s)
        if on_sample is not None:
            on_sample(TrialSample(t_s, int(np.isfinite(success.success_t_s).sum()), batch))

    return watch


def camera_states(bundle: ProgramBundle | None) -> Callable[[PoseBatch], PoseBatch]:
    """What gives a batch the program's state read from the LEDs by the camera
    (``camera_program_state``, the trajectory's ``program_state``): the program's
    ``led_states`` applied to each robot's ``led`` (a batch whose state the backend knows,
    or that no camera read, or of a program without ``led_states``, unchanged)."""
    if bundle is None or not bundle.led_states:
        return lambda batch: batch
    names = bundle.state_names()
    table = state_table(bundle.led_states, names)

    def read(batch: PoseBatch) -> PoseBatch:
        if (
            not isinstance(batch, Observation)
            or batch.program_state is not None
            or batch.led is None
            or batch.led_confidence is None
        ):
            return batch
        codes = states_from_leds(batch.led, batch.led_confidence, table)
        return dataclasses.replace(batch, camera_program_state=codes, program_states=names)

    return read


def _drive(
    backend, spec, program, uids, state, sinks, stop, watch, poses_at_run, read_states
) -> None:
    """Upload, start, observe, end: the trial proper (``read_states``: camera_states')."""
    writer, recorder, success = sinks
    if spec.upload:
        state.phase = "the upload"
        state.upload = backend.upload(program, cancel=stop)
        _check_stop(stop)
    wanted = np.asarray(uids, dtype=np.int64)

    def take(batch: PoseBatch) -> None:
        batch = read_states(_only(batch, wanted))
        state.t_s = batch.t_s - state.t0
        state.last = batch
        success.update(state.t_s, batch.uid, batch.x_mm, batch.y_mm, batch.t_s)
        recorder.log(state.t_s, batch)
        writer.add(state.t_s, batch)  # last: a flush takes the summary and recording with it
        watch(state.t_s, batch)
        _check_stop(stop)

    before = None
    if poses_at_run:
        state.phase = "the poses at RUN"
        before = _next_batch(backend, spec)
    state.phase = "the start commands"
    state.t0 = backend.clock.now()
    if before is not None:
        take(before)
    for step in spec.start:
        backend.command(step.command, step.duration_s)
        _check_stop(stop)
    state.phase = "the observation"
    remaining = max(0.0, spec.duration_s - (backend.clock.now() - state.t0))
    for batch in backend.observe(remaining, every_s=spec.sample_interval_s):
        take(batch)
    state.phase = "the end commands"
    for step in spec.end:
        backend.command(step.command, step.duration_s)
    backend.stop_broadcast()
    state.phase = "the end"


def _next_batch(backend: Backend, spec: TrialSpec) -> PoseBatch:
    """The next pose batch the backend makes (within a few sample intervals)."""
    observation = backend.observe(max(1.0, 5 * spec.sample_interval_s))
    try:
        for batch in observation:
            return batch
    finally:
        observation.close()
    raise TrialError(f"the {backend.name} backend gave no poses before RUN")


def _check_stop(stop: Callable[[], bool] | None) -> None:
    """End the trial here, as Ctrl-C would, if ``stop()`` says so."""
    if stop is not None and stop():
        raise KeyboardInterrupt


def _safe_stop(backend: Backend, reason: str) -> None:
    """Pause the robots and stop the broadcast if the backend still can; never raise."""
    try:
        backend.safe_stop(reason)
    except (Exception, KeyboardInterrupt) as error:  # said, never raised: the data comes next
        backend.notify(f"safe stop failed: {describe_error(error)}")


def _trial_uids(backend: Backend, spec: TrialSpec) -> tuple[int, ...]:
    """The robots of the trial: the spec's uids, which the backend must know, or all of its own."""
    known = tuple(int(u) for u in backend.uids)
    if spec.robots.uids is not None:
        missing = sorted(set(spec.robots.uids) - set(known))
        if missing:
            raise TrialError(
                f"the spec's robots {missing} are not among the {backend.name} backend's "
                f"robots {list(known)}"
            )
        return tuple(spec.robots.uids)
    if spec.robots.count is not None and spec.robots.count != len(known):
        raise TrialError(
            f"the spec asks for {spec.robots.count} robots, the {backend.name} backend has "
            f"{len(known)}"
        )
    return known


def _only(batch: PoseBatch, uids: np.ndarray) -> PoseBatch:
    """The batch restricted to ``uids`` (unchanged when it holds no others)."""
    keep = np.isin(batch.uid, uids)
    if keep.all():
        return batch
    changes = {
        f.name: getattr(batch, f.name)[keep]
        for f in dataclasses.fields(batch)
        if isinstance(getattr(batch, f.name), np.ndarray)
    }
    return dataclasses.replace(batch, **changes)


class _Recorder:
    """The swarm into the recording: field, obstacles, events where they are, robots by
    state, trails, best light (sim)."""

    def __init__(self, stream, root: str, field: LightField, spec: TrialSpec, uids) -> None:
        self.stream = stream
        self.uids = np.asarray(uids, dtype=np.int64)
        self.root = root
        self.field = field
        self.background = field_background(field)
        self.arena = spec.arena
        self.logger: TrialLogger | None = None

    def log(self, t_s: float, batch: PoseBatch) -> None:
        if self.logger is None:
            self.logger = TrialLogger(
                self.stream, state_names(batch), root=self.root, uids=self.uids
            )
            self.logger.log_field(
                self.background, self.arena.width_mm, self.arena.height_mm, BACKGROUND_MM_PER_PX
            )
            self.logger.log_obstacles(self.arena.obstacles)
        seen = np.isfinite(batch.x_mm) & np.isfinite(batch.y_mm)
        best = None
        if isinstance(batch, Observation) and batch.light is not None:
            read = np.asarray(batch.light)[np.asarray(batch.light) >= 0]
            best = float(read.min()) if read.size else None
        self.logger.log_sample(
            int(round(t_s * TICKS_PER_SECOND)),
            t_s,
            batch.uid[seen],
            batch.x_mm[seen],
            batch.y_mm[seen],
            batch_state(batch)[seen],
            best,
        )
        if self.field.timed:  # after log_sample, which sets the sample's time
            self.logger.log_events(self.field.minima(batch.t_s))  # at the world's time


def _summary(backend, spec, program, uids, state, writer, success, status) -> dict[str, Any]:
    """summary.json: how far the trial got (``status``, samples and lab seconds on the disk,
    the phase), how it went, successes and distances, and the spec it ran."""
    results = success.results()
    summary: dict[str, Any] = {
        "backend": backend.name,
        "program": spec.program,
        "image_sha256": program.sha256,
        "uids": [int(u) for u in uids],
        "robots": len(uids),
        "status": status,
        "phase": state.phase,
        "samples": writer.kept_samples,
        "rows": writer.kept_rows,
        "observed_s": round(writer.kept_t_s, 6),
        "interrupted": state.interrupted,
        "error": state.error,
        "successes": len(results["times_to_success_s"]),
        **results,
        "success_rule": spec.success.model_dump(),
        "state_names": list(writer.state_names),
        "upload": dataclasses.asdict(state.upload) if state.upload else None,
        "clock_start_s": state.t0,
        "spec": spec.model_dump(mode="json"),
    }
    last = state.last
    if isinstance(last, Observation) and last.success_t_s is not None:
        declared = np.isfinite(last.success_t_s)
        summary["declared_successes"] = int(declared.sum())
        summary["declared_times_s"] = {
            str(int(u)): float(t - state.t0)
            for u, t in zip(last.uid[declared], last.success_t_s[declared], strict=True)
        }
    # numpy scalars to plain numbers; a NaN or infinity that slipped through becomes null
    return json.loads(json.dumps(summary, default=_plain), parse_constant=lambda c: None)


def _plain(value: Any) -> Any:
    """JSON for numpy scalars; NaN and infinities become null."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value

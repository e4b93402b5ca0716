"""The lab's day on a virtual lab (``kilostation demo``), every step through the station's own
procedures and checked with what the station can see.

The lab starts in this process with the robots set down on a loose grid, one of them beside a
corner tag; its hidden truths make one robot weak (a worn motor pair). The day: the time scale
this machine carries with every camera frame tracked (a probe of the tracked share), the
robots placed clear of the corner tags (``place clear-corners``), the arena calibrated from
the cleared view (``calibrate arena``), the roster read (``calibrate roster``), the motors
calibrated (``calibrate motors``), the listener's neighbours placed near it and its distance
table surveyed (``calibrate distance``), CS-CPVM uploaded and verified robot by robot, the
trial run and matched with the preset, then again with the profiles (``trial match
--profiles``). A step that does not do what it meant to ends the day (exit 3, naming it);
the weak robot failing its motor calibration (and being named by a match) is the plan.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from station.apps.interrupts import EXIT_INTERRUPTED
from station.errors import StationError
from station.procedures.calibration.motor_plan import CALIBRATED_DRIFT_DEG_10CM, CALIBRATED_SHARE

EXIT_STEP_FAILED = 3  # a step of the day did not do what it meant to
PROBE_SCALE = 8.0  # the time scale the probe tries first
PROBE_S = 3.0  # lab seconds of camera frames the probe counts
PROBES = 3  # probes at most, each at the scale the last one suggests
MIN_SCALE = 0.5  # the slowest lab the demo runs
TRACKED_SHARE = 0.95  # the share of the camera's frames a chosen time scale must leave tracked
SCALE_MARGIN = 0.8  # the chosen scale leaves this share of the measured capacity used
GRID_SPACING_MM = 150.0  # where the robots are set down: apart enough for every procedure
NEIGHBOUR_MM = (34.0, 50.0, 67.0, 85.0)  # the survey's neighbours (centres; 33 mm: touching)
NEIGHBOUR_TOLERANCE_MM = 5.0  # how near their places they must end
ROSTER_BITS = 16  # uid bits read
UPLOAD_ATTEMPTS = 3  # uploads of the trial's program until every robot is programmed


class StepFailed(StationError):
    """A step of the day that did not do what it meant to (its name and why)."""

    def __init__(self, step: str, why: str) -> None:
        super().__init__(f"{step}: {why}")
        self.step = step


@dataclass(frozen=True)
class DayPlan:
    """The day's options: robots, the trial's lab seconds and simulated runs, the seed, the
    output folder, the time scale (None: probed) and the survey's lab seconds."""

    robots: int
    duration_s: float
    runs: int
    seed: int
    out: Path
    time_scale: float | None = None
    survey_s: float = 60.0

    @property
    def listener(self) -> int:
        """The robot wired for the distance survey: the one set down nearest the grid's
        centre (robot 1 starts beside a corner tag)."""
        xy = start_grid(self.robots)[1:]
        return int(np.argmin(np.hypot(xy[:, 0], xy[:, 1]))) + 2

    @property
    def lab_folder(self) -> Path:
        """The calibration lab folder of the day."""
        return self.out / "lab"


def say(text: str) -> None:
    """One line of the day on stdout."""
    print(f"demo: {text}", flush=True)


def warn(text: str) -> None:
    """A note from a step, on stderr."""
    print(f"demo: {text}", file=sys.stderr, flush=True)


# ----- where the robots start -------------------------------------------------------------
def start_grid(robots: int) -> np.ndarray:
    """(robots, 2) a loose grid at the arena's centre, GRID_SPACING_MM apart."""
    columns = math.ceil(math.sqrt(robots * 1.25))
    k = np.arange(robots)
    rows = math.ceil(robots / columns)
    x = (k % columns - (columns - 1) / 2) * GRID_SPACING_MM
    y = (k // columns - (rows - 1) / 2) * GRID_SPACING_MM
    return np.column_stack([x, y])


def start_poses(robots: int, arena) -> tuple[tuple[float, float, float], ...]:
    """Where the robots are set down: the loose grid, all facing along x (the roster's
    straight drive then keeps them apart), robot 1 beside the first corner tag (its body
    within the tags' margin), facing the arena's centre."""
    xy = start_grid(robots)
    corner = arena.corner_tags[0]
    inward = -np.sign(corner)
    xy[0] = corner + inward * np.array([arena.corner_tag_size_mm / 2 + 16.5 + 5.0, 0.0])
    theta = np.zeros(robots)
    theta[0] = math.atan2(-xy[0, 1], -xy[0, 0])
    return tuple((float(x), float(y), float(t)) for (x, y), t in zip(xy, theta, strict=True))


def lab_config(plan: DayPlan, scale: float):
    """The day's lab: physical robots (hidden truths, one weak) set down by ``start_poses``."""
    from sim_backend.virtual_lab.lab import LiveLabConfig
    from station.procedures.placement import Arena

    arena = Arena()
    poses = start_poses(plan.robots, arena)
    return LiveLabConfig(robots=plan.robots, time_scale=scale, seed=plan.seed, poses=poses)


# ----- the day ----------------------------------------------------------------------------
class LabDay:
    """The lab of the day (started by ``open_lab``), its backends and its steps."""

    def __init__(self, plan: DayPlan, registry) -> None:
        self.plan = plan
        self.registry = registry
        self.lab = None
        self.debug_port: str | None = None
        self.record: dict[str, Any] = {"steps": {}}  # what day.json keeps

    def done(self, name: str, line: str, **facts: Any) -> None:
        """Step ``name`` did what it meant to: its line printed, its facts kept."""
        say(line)
        self.record["steps"][name] = {"line": line, **facts}

    def save(self, out: Path) -> Path:
        """Write what the day did to ``out/day.json``."""
        path = out / "day.json"
        path.write_text(json.dumps(_plain(self.record), indent=1, allow_nan=False) + "\n")
        return path

    # the lab and its backends
    def open_lab(self, scale: float) -> None:
        """Start the lab at ``scale`` (closing one started before) and wire the listener."""
        from sim_backend.virtual_lab.lab import VirtualLab

        self.close_lab()
        self.lab = VirtualLab(lab_config(self.plan, scale), self.registry)
        self.debug_port = self.lab.wire_listener(self.plan.listener)

    def close_lab(self) -> None:
        """Close the lab (if open)."""
        if self.lab is not None:
            self.lab.close()
            self.lab = None

    @property
    def weak_uids(self) -> tuple[int, ...]:
        """The lab's weak robots (hidden truths: the plan the day is judged against)."""
        uids = [robot.uid for robot in self.lab.robots]
        return tuple(int(uids[row]) for row in np.flatnonzero(self.lab.truths.weak))

    def backend(self, *, roster=None, calibration=None):
        """A backend on the lab through its pty and camera stream (the station's opener)."""
        from station.backend import open_swarm, read_swarm

        swarm = read_swarm(
            "virtual", lab=self.lab.lab_file(), calibration=calibration, roster=roster
        )
        return open_swarm(swarm, registry=self.registry, notify=warn)

    def program(self, name: str):
        """A registered program's image."""
        return self.registry.get(name).program

    def session(self, what: str, plan_s: float):
        """A calibration Session on the day's lab folder, with a progress bar and Ctrl-C."""
        from station.apps.progress import calibration_session

        return calibration_session(self.plan.lab_folder, plan_s, f"demo: {what}")

    def kept_calibration(self):
        """The arena calibration the lab made before the robots were set down (``calibrate
        arena`` on the camera's view of the empty arena): a robot beside a corner tag hides
        it, so placement works with this one and the arena is calibrated again once clear."""
        from sim_backend.virtual_lab.camera import ArenaScene, VirtualCamera
        from station.backend.sim import cleared_arena_calibration

        config = self.lab.config
        arena = config.world.arena
        scene = ArenaScene(width_mm=arena.width_mm, height_mm=arena.height_mm)
        camera = VirtualCamera(
            config.camera_model, scene=scene, imaging=config.imaging, seed=config.seed
        )
        return cleared_arena_calibration(camera)

    def provenance(self, backend):
        """What a profile says it was measured with."""
        from calibration.profiles import Provenance, now_iso

        return Provenance(
            measured_at=now_iso(),
            camera=str(backend.camera),
            arena_calibration=str(self.plan.lab_folder / "arena.json"),
            backend="virtual",
        )

    @property
    def arena_mm(self) -> tuple[float, float]:
        arena = self.lab.lab_file().arena
        return (arena.width_mm, arena.height_mm)

    @property
    def roster_file(self) -> Path:
        return self.plan.lab_folder / "roster.toml"

    @property
    def arena_file(self) -> Path:
        return self.plan.lab_folder / "arena.json"


def step(name: str) -> Callable:
    """A step of the day: its failures (the station's, calibration's and the backend's
    errors: a camera stream that stops, a lost port) become StepFailed(name)."""

    def wrap(function: Callable) -> Callable:
        def run(day: LabDay, *args: Any) -> Any:
            from calibration.errors import CalibrationError, Interrupted
            from station.backend import BackendError

            try:
                return function(day, *args)
            except Interrupted:
                raise KeyboardInterrupt from None
            except (StationError, CalibrationError, BackendError) as error:
                if isinstance(error, StepFailed):
                    raise
                raise StepFailed(name, str(error)) from None

        run.__doc__ = function.__doc__
        return run

    return wrap


@step("time scale")
def choose_time_scale(day: LabDay) -> float:
    """The time scale this machine carries with every frame tracked: a lab at PROBE_SCALE and
    the share of its camera's frames the station tracks over PROBE_S lab s; below
    TRACKED_SHARE, the lab again at the scale that leaves the tracker SCALE_MARGIN of what it
    managed, probed again (at most PROBES times). The lab is left open at the scale chosen."""
    given = day.plan.time_scale
    day.open_lab(given or PROBE_SCALE)
    if given is not None:
        day.done("time scale", f"time scale {given:g}x (as asked; not probed)", scale=given,
                 tracked_share=None)  # fmt: skip
        return given
    scale, tried = PROBE_SCALE, []
    for _ in range(PROBES):
        share = tracked_share(day)
        tried.append(f"{100 * share:.0f}% at {scale:g}x")
        lower = max(MIN_SCALE, math.floor(scale * share * SCALE_MARGIN * 2) / 2)
        if share >= TRACKED_SHARE or lower >= scale:
            break
        scale = lower
        day.open_lab(scale)
    line = (
        f"time scale {scale:g}x: the station tracked {', then '.join(tried)} of the camera's "
        f"{day.lab.config.camera_fps:g} frames per lab s"
    )
    day.done("time scale", line, scale=scale, tracked_share=round(share, 3))
    return scale


def tracked_share(day: LabDay) -> float:
    """The share of the lab camera's frames the station tracks over PROBE_S lab s."""
    from station.procedures.calibration import tracks as tr
    from station.procedures.calibration.preflight import tracked_frames

    with day.backend(calibration=day.kept_calibration()) as backend:
        uids = np.array(backend.uids, dtype=np.int64)
        tr.record(backend, 1.0, None, uids)  # the first frames: the tracker's start-up
        look = tr.tracks_from_batches(backend.observe(PROBE_S), uids)
    return min(1.0, tracked_frames(look) / (day.lab.config.camera_fps * PROBE_S))


@step("place clear-corners")
def place_clear_of_corners(day: LabDay) -> None:
    """``place clear-corners``: the robots on or near a corner tag driven just clear of it."""
    from station.procedures.placement import Arena, PlacementOptions, place_robots

    with day.backend(calibration=day.kept_calibration()) as backend:
        result = place_robots(backend, day.program("placement"), None, Arena(), PlacementOptions())
    moved = [r.uid for r in result.robots if r.moves]
    failed = {r.uid: r.reason for r in result.robots if not r.placed}
    if failed:
        raise StepFailed("place clear-corners", _named(failed))
    line = (
        f"place clear-corners: {len(result.robots)} of {len(result.robots)} robots clear of the "
        f"corner tags ({_uids(moved) or 'none'} moved) in {result.lab_s:.0f} lab s"
    )
    day.done("place clear-corners", line, moved=moved, lab_s=result.lab_s)


@step("calibrate arena")
def calibrate_arena(day: LabDay) -> None:
    """``calibrate arena``: pixels -> mm from a frame of the cleared arena, saved to LAB."""
    from station.procedures.calibration import tracks as tr

    day.plan.lab_folder.mkdir(parents=True, exist_ok=True)
    with day.backend() as backend:
        uids = np.array(backend.uids, dtype=np.int64)
        tr.record(backend, 0.5, None, uids)  # the first frame calibrates the backend
        calibration = backend.calibration
    if calibration is None or len(calibration.corner_tags_used) < 4:
        raise StepFailed("calibrate arena", "the corner tags are not all in view")
    calibration.save(day.arena_file)
    line = (
        f"calibrate arena: corner tags {list(calibration.corner_tags_used)}, reprojection error "
        f"{calibration.reprojection_error_mm:.2f} mm; wrote {day.arena_file}"
    )
    day.done("calibrate arena", line, error_mm=calibration.reprojection_error_mm)


@step("calibrate roster")
def calibrate_roster(day: LabDay) -> None:
    """``calibrate roster``: every robot's uid read with READUID and the camera."""
    from station.procedures.calibration.roster import RosterOptions, read_roster

    settings = RosterOptions(bits=ROSTER_BITS, arena_mm=day.arena_mm)
    with day.backend(calibration=day.arena_file) as backend:
        tags = sorted(backend.uids)
        with day.session("calibrate roster", settings.plan_s()) as session:
            result = read_roster(backend, tags, session, settings)
    unread = {
        r.tag: r.problem or "a duplicate uid"
        for r in result.readings
        if r.tag not in set(result.roster.tags.tolist())
    }
    if unread:
        raise StepFailed("calibrate roster", "tags not read: " + _named(unread))
    line = (
        f"calibrate roster: {len(result.roster)} of {len(result.readings)} uids read in "
        f"{result.lab_s:.0f} lab s; wrote {result.roster_path}"
    )
    uids = {r.tag: r.uid for r in result.readings}
    day.done("calibrate roster", line, uids=uids, lab_s=result.lab_s)


@step("calibrate motors")
def calibrate_motors(day: LabDay) -> dict[int, str]:
    """``calibrate motors``: every robot's motors to the targets, verified; the weak robots
    alone may fail (the plan). Returns the robots that failed and why."""
    from station.procedures.calibration.motors import MotorOptions
    from station.procedures.calibration.motors import calibrate_motors as calibrate

    settings = MotorOptions(arena_mm=day.arena_mm)
    with (
        day.backend(roster=day.roster_file, calibration=day.arena_file) as backend,
        day.session("calibrate motors", settings.plan_s(len(backend.uids))) as session,
    ):
        result = calibrate(
            backend, day.program("calibration"), session, settings, day.provenance(backend)
        )
    within = result.within(CALIBRATED_SHARE, CALIBRATED_DRIFT_DEG_10CM)
    weak = set(day.weak_uids)
    off = {
        int(uid): result.outcomes.get(int(uid)) or "outside 5% of the targets"
        for uid, ok in zip(result.uids.tolist(), within.tolist(), strict=True)
        if int(uid) not in weak and (not ok or result.outcomes.get(int(uid)))
    }
    if off:
        raise StepFailed("calibrate motors", "robots not calibrated: " + _named(off))
    failed = result.failed
    calibrated = len(result.uids) - len(failed) + len(result.before)
    line = (
        f"calibrate motors: {calibrated} of {len(result.uids) + len(result.before)} robots "
        f"within {100 * CALIBRATED_SHARE:g}% and {CALIBRATED_DRIFT_DEG_10CM:g} deg/10 cm in "
        f"{result.lab_s:.0f} lab s"
        + (f"; failed as planned (weak): {_named(failed)}" if failed else "")
    )
    errors = {
        int(uid): {key: float(result.errors[key][row]) for key in result.errors}
        for row, uid in enumerate(result.uids.tolist())
    }
    day.done("calibrate motors", line, failed=failed, errors=errors, lab_s=result.lab_s)
    return failed


@step("place the listener's neighbours")
def place_neighbours(day: LabDay, uncalibrated: dict[int, str]) -> None:
    """``place poses``: the calibrated robots nearest the listener moved to NEIGHBOUR_MM from
    it, so the survey hears it over 33..100 mm (a robot whose motors failed their
    calibration is left where it is)."""
    from station.procedures.calibration.homing import poses_now
    from station.procedures.placement import Arena, PlacementOptions, Targets, place_robots

    listener = day.plan.listener
    with day.backend(roster=day.roster_file, calibration=day.arena_file) as backend:
        uids = np.array(sorted(backend.uids), dtype=np.int64)
        x, y, _ = poses_now(backend, uids)
        at = np.flatnonzero(uids == listener)[0]
        gap = np.hypot(x - x[at], y - y[at])
        gap[at] = np.inf
        gap[np.isin(uids, list(uncalibrated)) | np.isnan(gap)] = np.inf
        near = np.argsort(gap)[: len(NEIGHBOUR_MM)]
        near = near[np.isfinite(gap[near])]
        if near.size == 0:
            raise StepFailed("place the listener's neighbours", "no calibrated robot to move")
        angle = np.arctan2(y[near] - y[at], x[near] - x[at])
        radius = np.array(NEIGHBOUR_MM[: near.size])
        goal = np.column_stack([x[at] + radius * np.cos(angle), y[at] + radius * np.sin(angle)])
        targets = Targets(goal, np.full(near.size, np.nan), tuple(int(u) for u in uids[near]))
        options = PlacementOptions(tolerance_mm=NEIGHBOUR_TOLERANCE_MM)
        result = place_robots(backend, day.program("placement"), targets, Arena(), options)
    failed = {r.uid: r.reason for r in result.robots if r.reason not in ("placed", "no target")}
    if failed:
        raise StepFailed("place the listener's neighbours", _named(failed))
    line = (
        f"place poses: {_uids(uids[near].tolist())} moved to {', '.join(f'{r:g}' for r in radius)}"
        f" mm from the listener, uid {listener}, in {result.lab_s:.0f} lab s"
    )
    day.done("place the listener's neighbours", line, moved=uids[near].tolist(), lab_s=result.lab_s)


@step("calibrate distance")
def calibrate_distance(day: LabDay) -> None:
    """``calibrate distance``: the listener's IR tables and message model from a survey."""
    from station.procedures.calibration.distance import DistanceOptions
    from station.procedures.calibration.distance import calibrate_distance as calibrate

    settings = DistanceOptions(survey_s=day.plan.survey_s)
    listener = day.plan.listener
    with (
        day.backend(roster=day.roster_file, calibration=day.arena_file) as backend,
        day.session("calibrate distance", settings.plan_s()) as session,
    ):
        result = calibrate(
            backend, listener, day.debug_port, session,
            survey_program=day.program("survey"),
            calibration_program=day.program("calibration"),
            options=settings, provenance=day.provenance(backend),
        )  # fmt: skip
    if not result.written or not np.isfinite(result.rms_error_mm):
        raise StepFailed("calibrate distance", f"robot {listener}'s tables were not fitted")
    line = (
        f"calibrate distance: listener uid {listener} heard {result.survey.sender.size} "
        f"messages; tables written, estimates {result.rms_error_mm:.2f} mm RMS off the camera "
        f"at 33..100 mm"
    )
    day.done("calibrate distance", line, listener=listener, rms_error_mm=result.rms_error_mm,
             messages=int(result.survey.sender.size), lab_s=result.lab_s)  # fmt: skip


@step("upload cs-cpvm")
def upload_program(day: LabDay, backend, name: str) -> None:
    """The trial's program uploaded with verification until every robot is seen programmed
    (UPLOAD_ATTEMPTS uploads at most, as ``calibrate motors`` does with its program)."""
    for attempt in range(1, UPLOAD_ATTEMPTS + 1):
        result = backend.upload(day.program(name))
        if not result.verified:
            raise StepFailed("upload cs-cpvm", "the camera could not verify the upload")
        missing = {
            uid: "not programmed" if ok is False else "not verified (not seen)"
            for uid, ok in result.programmed.items()
            if ok is not True
        }
        if not missing:
            break
        warn(f"upload {name}: {_named(missing)} after upload {attempt} of {UPLOAD_ATTEMPTS}")
    if missing:
        raise StepFailed("upload cs-cpvm", _named(missing))
    line = (
        f"upload {name}: {len(result.programmed)} of {len(result.programmed)} robots verified "
        f"programmed ({attempt} uploads, {result.passes_completed} passes in the last)"
    )
    day.done("upload", line, programmed=result.programmed, uploads=attempt,
             passes=result.passes_completed)  # fmt: skip


def _plain(value: Any) -> Any:
    """``value`` as json writes it: numpy numbers as Python's, NaN as null, keys as text."""
    if isinstance(value, dict):
        return {str(key): _plain(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(item) for item in value]
    value = value.item() if isinstance(value, np.generic) else value
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _uids(uids) -> str:
    return ", ".join(f"uid {int(u)}" for u in uids)


def _named(problems: dict[int, str]) -> str:
    return "; ".join(f"uid {uid} {why}" for uid, why in sorted(problems.items()))


# ----- the trial and its matches ----------------------------------------------------------
def movers(outcome) -> set[int]:
    """The robots a match names as moving unlike the model."""
    from station.procedures.matching.verdict import motion_outliers

    return {int(u) for u in motion_outliers(outcome.result.motion)}


def run_day(plan: DayPlan, spec, matched_trial: Callable, matched_kept_run: Callable) -> int:
    """The whole day (see the module docstring), what it did kept in ``out/day.json``; the
    exit status: 0 as planned, 3 when a step failed (named), 130 when stopped."""
    from sim_backend.programs import load_registry
    from station.procedures.trials.warmup import warm_kernels

    registry = load_registry()
    warm_kernels(spec, registry)  # before the lab in this process films anything
    day = LabDay(plan, registry)
    started = time.monotonic()
    status = EXIT_INTERRUPTED
    try:
        status = _the_day(day, spec, matched_trial, matched_kept_run)
    except StepFailed as failure:
        say(f"FAILED at {failure}")
        day.record["failed"] = {"step": failure.step, "why": str(failure)}
        status = EXIT_STEP_FAILED
    finally:  # also on Ctrl-C: what the steps did is kept
        day.close_lab()
        day.record["wall_s"] = round(time.monotonic() - started, 1)
        day.record["exit_status"] = status
        day.save(plan.out)
    if status == 0:
        say(
            f"the day went as planned in {day.record['wall_s']:.0f} s; wrote {plan.out / 'day.json'}"
        )
    return status


def _the_day(day: LabDay, spec, matched_trial: Callable, matched_kept_run: Callable) -> int:
    """The steps in order (each raises StepFailed), the two matches and the last check."""
    from station.procedures.trials.matched import MatchedSettings, read_kept_run
    from station.procedures.trials.profiles import load_lab_profiles

    plan, registry = day.plan, day.registry
    choose_time_scale(day)
    weak = day.weak_uids
    day.record["weak_uids"] = list(weak)
    say(f"the lab's weak robot (hidden from the station; the plan): {_uids(weak)}")
    place_clear_of_corners(day)
    calibrate_arena(day)
    calibrate_roster(day)
    uncalibrated = calibrate_motors(day)
    place_neighbours(day, uncalibrated)
    calibrate_distance(day)
    backend = day.backend(roster=day.roster_file, calibration=day.arena_file)

    def release() -> None:  # the simulated runs have the machine to themselves
        backend.close()
        day.close_lab()

    outcomes: dict[str, Any] = {}
    with backend:
        upload_program(day, backend, spec.program)
        status = matched_trial(backend, spec, plan.out, registry, MatchedSettings(runs=plan.runs),
                               PRESET, release=release, keep=outcomes)  # fmt: skip
    if status != 0:
        return status
    settings = MatchedSettings(runs=plan.runs, profiles=load_lab_profiles(plan.lab_folder))
    status = matched_kept_run(spec, read_kept_run(plan.out), plan.out / "profiles", registry,
                              settings, PROFILED, spec_name=str(plan.out / "trial.toml"),
                              keep=outcomes)  # fmt: skip
    if status != 0:
        return status
    return judge_matches(day, outcomes, set(weak))


PRESET, PROFILED = "demo (preset)", "demo (profiles)"


def judge_matches(day: LabDay, outcomes: dict[str, Any], weak: set[int]) -> int:
    """The day's last check: the match with the profiles names no robot's motion but the weak
    ones' (a weak robot measured has a profile and may be named by neither), and every weak
    robot was named, by its motor calibration or a match; 0 as planned, else StepFailed."""
    named = {what: movers(outcomes[what]) for what in (PRESET, PROFILED)}
    failed = set(day.record["steps"]["calibrate motors"]["failed"])
    day.record["matches"] = {
        key: {
            "headline": outcomes[what].result.verdict.headline,
            "moving_unlike_the_model": sorted(named[what]),
        }
        for key, what in (("preset", PRESET), ("profiles", PROFILED))
    }
    say(
        f"moving unlike the model: with the preset {_uids(sorted(named[PRESET])) or 'none'}; "
        f"with the profiles {_uids(sorted(named[PROFILED])) or 'none'}"
    )
    others = named[PROFILED] - weak
    if others:
        raise StepFailed(
            "trial match --profiles",
            f"calibrated robots move unlike their profiles: {_uids(sorted(others))}",
        )
    unnamed = weak - failed - named[PRESET] - named[PROFILED]
    if unnamed:
        raise StepFailed(
            "trial match --profiles", f"the weak robot {_uids(sorted(unnamed))} was never named"
        )
    return 0

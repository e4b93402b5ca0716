"""Motor calibration of every robot at once: measure with the camera, fit, write, verify.

1. Sweep with the stock firmware: CALIB TURN_LEFT, TURN_RIGHT and STRAIGHT move every robot
   with the same values; the camera gives each robot's pivot rate (heading rate, checked
   against a circle fit of its path), straight speed and heading drift at each value.
2. Fit per-robot curves (``motor_models``) and choose each robot's values for the targets
   (pivot rate ``turn_deg_s`` on each side; straight speed ``speed_mm_s`` with no drift),
   never above kilolib's limit of 90 unless ``force``.
3. Upload the station's calibration program and refine: write every robot's values
   (addressed WriteMotors), run the motion checks (each robot moves with its own values),
   add what was measured to its points and fit again, weighted near its values (a local
   line, so a curve that bends is followed), until every robot is within the tolerances or
   the rounds are used up.
4. Verify: RESET (each robot reloads the values from its EEPROM), RUN, measure the motion
   checks again and report every robot's error against the targets.

A robot that is not seen well enough in a step gets no figure there (never a guess); one
that never moves, or cannot reach a target within the measured range, is reported. Every
step's measurements are kept in ``motors.json`` in the lab folder, so an interrupted
calibration resumes at the step where it stopped.

The parts: ``motor_plan`` (options, result), ``motor_record`` (the resumable record),
``motor_steps`` (driving the swarm step by step), ``motor_choice`` (fitting, choosing values,
judging the result); this module runs them in order and writes the profiles.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np
from pydantic import ValidationError

from calibration import motor_models as mm
from calibration.errors import MeasurementError
from calibration.profiles import (
    MotorProfile,
    PivotFit,
    Provenance,
    StraightFit,
    now_iso,
    profile_problems,
    save_section,
)
from ohc_protocol.calibration_program import EVERY_ROBOT
from ohc_protocol.program import Program
from station.backend import Backend
from station.procedures.calibration.motor_choice import judge
from station.procedures.calibration.motor_plan import (
    CALIBRATED_DRIFT_DEG_10CM,
    CALIBRATED_SHARE,
    MOTIONS,
    MotorOptions,
    MotorResult,
)
from station.procedures.calibration.motor_record import MotorRecord
from station.procedures.calibration.motor_steps import MotorSteps
from station.procedures.calibration.session import Session

__all__ = ["MotorOptions", "MotorResult", "calibrate_motors", "motor_sections"]


def calibrate_motors(
    backend: Backend,
    program: Program,
    session: Session,
    options: MotorOptions | None = None,
    provenance: Provenance | None = None,
    place: Callable[[int | None], None] | None = None,
) -> MotorResult:
    """Calibrate the motors of every robot the backend tracks (see the module docstring);
    ``program`` is the station's calibration program image. Writes every robot's motors
    section into its profile in the lab folder (``provenance`` says with what).

    With ``place`` the values are refined and saved the stock way, one robot at a time:
    ``place(uid)`` must leave robot ``uid`` alone in the OHC's range (the station says so,
    the user moves the robots), then CALIB modes refine its values and CALIB SAVE stores
    them with its uid; ``place(None)`` brings every robot back. The calibration program
    then only verifies."""
    options = options or MotorOptions()
    uids = np.array(sorted(backend.uids), dtype=np.int64)
    if uids.size == 0:
        raise MeasurementError("the backend tracks no robot (is the roster empty?)")
    if (uids >= EVERY_ROBOT).any():
        raise MeasurementError(f"uid {EVERY_ROBOT} addresses every robot; no robot may have it")
    started = backend.clock.now()
    record = MotorRecord(session, uids, options)
    if record.uids.size == 0:
        session.note("every robot was calibrated before; nothing to do")
        return nothing_to_do(record)
    steps = MotorSteps(backend, record, program)
    steps.sweep()
    curves = steps.refine() if place is None else steps.refine_stock(place)
    measured = steps.verify()
    steps.finish()
    result = judge(record, curves, steps.final_values, measured, backend.clock.now() - started)
    provenance = provenance or Provenance(measured_at=now_iso(), backend=backend.name)
    home = np.array(record.data["home"], dtype=float)
    seen = set(record.uids[np.isfinite(home[:, 0])].tolist())
    outcomes = motor_outcomes(result, steps.running, seen, options)
    for row, uid in enumerate(result.uids.tolist()):
        if uid not in steps.running or uid not in seen or not _verified(result, uid):
            continue  # a robot not measured gets no profile
        try:
            section = motor_section(result, options, provenance, row)
        except ValidationError as error:
            outcomes[uid] = f"no profile written: {profile_problems(error)}"
            continue
        save_section(session.folder.path, uid, motors=section)
    before = record.calibrated_before
    record.finish(outcomes)
    return replace(result, outcomes=outcomes, before=before)


NOT_RUNNING = (
    "did not run the calibration program after {attempts} uploads (out of the OHC's reach?)"
)


def motor_outcomes(
    result: MotorResult, running: set[int], seen: set[int], options: MotorOptions
) -> dict[int, str | None]:
    """Every robot's outcome: None when it was seen, ran the program, was verified and is
    within ``CALIBRATED_SHARE`` of the targets and ``CALIBRATED_DRIFT_DEG_10CM``; else why not (its problems, or how
    far off)."""
    within = result.within(CALIBRATED_SHARE, CALIBRATED_DRIFT_DEG_10CM)
    outcomes: dict[int, str | None] = {}
    for row, uid in enumerate(result.uids.tolist()):
        own = [p.split(": ", 1)[1] for p in result.problems if p.startswith(f"robot {uid}: ")]
        if uid not in seen:
            outcomes[uid] = "never seen by the camera (is its tag in view, is the roster right?)"
        elif uid not in running:
            outcomes[uid] = NOT_RUNNING.format(attempts=options.upload_attempts)
        elif not _verified(result, uid):
            outcomes[uid] = "not measured in the verification (not seen, crowded or at a wall)"
        elif within[row]:
            outcomes[uid] = None
        else:
            e = result.errors
            off = (
                f"off the targets: left {e['left_pct'][row]:+.1f}%, right "
                f"{e['right_pct'][row]:+.1f}%, speed {e['speed_pct'][row]:+.1f}%, drift "
                f"{e['drift_deg_10cm'][row]:+.1f} deg/10 cm"
            )
            outcomes[uid] = "; ".join([off, *own])
    return outcomes


def _verified(result: MotorResult, uid: int) -> bool:
    """Whether the verification measured every figure of robot ``uid``."""
    row = int(np.flatnonzero(result.uids == uid)[0])
    return all(np.isfinite(v[row]) for v in result.measured.values()) and bool(
        np.isfinite(result.values[row]).all()
    )


def nothing_to_do(record: MotorRecord) -> MotorResult:
    """The result of a run that found every robot calibrated before."""
    empty = np.zeros(0)
    return MotorResult(
        uids=np.zeros(0, np.int64),
        values=np.zeros((0, 4)),
        measured={k: empty for k in ("left_deg_s", "right_deg_s", "speed_mm_s", "drift_deg_10cm")},
        errors={k: empty for k in ("left_pct", "right_pct", "speed_pct", "drift_deg_10cm")},
        reachable=np.zeros(0, bool),
        curves={},
        lab_s=0.0,
        spread_before_pct=float("nan"),
        before=record.calibrated_before,
    )


def motor_sections(
    result: MotorResult, options: MotorOptions, provenance: Provenance
) -> dict[int, MotorProfile]:
    """Every robot's profile section from a calibration's result."""
    return {
        uid: motor_section(result, options, provenance, row)
        for row, uid in enumerate(result.uids.tolist())
    }


def motor_section(
    result: MotorResult, options: MotorOptions, provenance: Provenance, row: int
) -> MotorProfile:
    """Robot ``row``'s profile section (a ValidationError when a figure is out of bounds)."""
    left, right, straight = (result.curves[m] for m in MOTIONS)
    values = [None if np.isnan(v) else int(v) for v in result.values[row]]
    measured = {k: _opt(v[row]) for k, v in result.measured.items()}
    return MotorProfile(
        turn_left=values[0],
        turn_right=values[1],
        straight_left=values[2],
        straight_right=values[3],
        target_turn_deg_s=options.turn_deg_s,
        target_speed_mm_s=options.speed_mm_s,
        reachable=bool(result.reachable[row]),
        left=_pivot_fit(left, row),
        right=_pivot_fit(right, row),
        straight=StraightFit(
            speed=tuple(_opt(c) for c in straight.speed[row]),
            drift=tuple(_opt(c) for c in straight.drift[row]),
            low=tuple(_opt(c) for c in straight.low[row]),
            high=tuple(_opt(c) for c in straight.high[row]),
        ),
        provenance=provenance,
        **measured,
    )


def _pivot_fit(curve: mm.PivotCurve, row: int) -> PivotFit:
    return PivotFit(
        slope=_opt(curve.slope[row]),
        intercept=_opt(curve.intercept[row]),
        low=_opt(curve.low[row]),
        high=_opt(curve.high[row]),
    )


def _opt(value) -> float | None:
    """A float, or None for NaN."""
    return float(value) if np.isfinite(value) else None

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

import numpy as np

from calibration import motor_models as mm
from calibration.errors import MeasurementError
from calibration.profiles import (
    MotorProfile,
    PivotFit,
    Provenance,
    StraightFit,
    now_iso,
    save_section,
)
from ohc_protocol.calibration_program import EVERY_ROBOT
from ohc_protocol.program import Program
from station.backend import Backend
from station.procedures.calibration.motor_choice import judge
from station.procedures.calibration.motor_plan import MOTIONS, MotorOptions, MotorResult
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
    steps = MotorSteps(backend, record, program)
    steps.sweep()
    curves = steps.refine() if place is None else steps.refine_stock(place)
    measured = steps.verify()
    steps.finish()
    result = judge(record, curves, steps.final_values, measured, backend.clock.now() - started)
    provenance = provenance or Provenance(measured_at=now_iso(), backend=backend.name)
    for uid, section in motor_sections(result, options, provenance).items():
        save_section(session.folder.path, uid, motors=section)
    return result


def motor_sections(
    result: MotorResult, options: MotorOptions, provenance: Provenance
) -> dict[int, MotorProfile]:
    """Every robot's profile section from a calibration's result."""
    left, right, straight = (result.curves[m] for m in MOTIONS)
    sections = {}
    for row, uid in enumerate(result.uids.tolist()):
        values = [None if np.isnan(v) else int(v) for v in result.values[row]]
        measured = {k: _opt(v[row]) for k, v in result.measured.items()}
        sections[uid] = MotorProfile(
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
    return sections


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

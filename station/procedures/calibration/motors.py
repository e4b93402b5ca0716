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
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from calibration import motor_models as mm
from calibration.columns import column_mean
from calibration.errors import MeasurementError
from calibration.profiles import (
    MotorProfile,
    PivotFit,
    Provenance,
    StraightFit,
    now_iso,
    save_section,
)
from ohc_protocol.calib import (
    MOTOR_SAFE_MAX,
    calib_save,
    calib_straight,
    calib_turn_left,
    calib_turn_right,
    calib_uid,
)
from ohc_protocol.calibration_program import (
    CALIBRATION_TYPE,
    EVERY_ROBOT,
    CheckMotion,
    MotionCheck,
    StopMotion,
    WriteMotors,
)
from ohc_protocol.kilolib import TICKS_PER_SECOND
from ohc_protocol.program import Program
from station.backend import Backend
from station.procedures.calibration import tracks as tr
from station.procedures.calibration.homing import HomingPlan, go_home, poses_now
from station.procedures.calibration.session import Session

RECORD = "motors.json"
MOTIONS = ("left", "right", "straight")
# A round of motion checks. Drive, half turn left, drive back, half turn left: the second
# half turn about the left leg undoes the first one's shift of the centre, so a robot near
# its targets ends where it began; then two half turns right. Every figure is the mean of
# two motions.
CHECK_SEQUENCE = (
    ("straight-a", "straight"),
    ("left-a", "left"),
    ("straight-b", "straight"),
    ("left-b", "left"),
    ("right-a", "right"),
    ("right-b", "right"),
)
CHECKS = {"left": CheckMotion.LEFT, "right": CheckMotion.RIGHT, "straight": CheckMotion.FORWARD}
FIGURES = ("rate_deg_s", "circle_deg_s", "radius_mm", "speed_mm_s", "drift_deg_s")
CONTACT_MM = 34.0  # centres closer than this: the robots (33 mm across) touch
WALL_MM = 17.5  # a centre closer than this to a wall: the robot (16.5 mm radius) touches it
HOMING_PLAN_S = 40.0  # lab seconds a homing takes, about (for the progress bar)
WORKING_MARGIN = 2.0  # units a straight value may lie outside the values a motor pivoted at


class MotorOptions(BaseModel):
    """Targets, the sweep, the windows (lab s) and when a robot counts as calibrated."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    turn_deg_s: float = Field(45.0, gt=0, description="target pivot rate, each side")
    speed_mm_s: float = Field(10.0, gt=0, description="target straight speed")
    force: bool = Field(False, description="allow motor values above kilolib's limit of 90")
    sweep_turn: tuple[int, ...] = Field((50, 58, 66, 74, 82, 90), min_length=2)
    sweep_straight: tuple[tuple[int, int], ...] = Field(
        ((62, 62), (74, 66), (68, 68), (66, 74), (74, 74)), min_length=3
    )
    turn_s: float = Field(4.0, gt=0, description="lab seconds of a check's pivot (a half turn)")
    straight_s: float = Field(8.0, gt=0, description="lab seconds of a check's straight drive")
    sweep_s: float = Field(2.0, gt=0, description="lab seconds of each motion of the sweep")
    settle_s: float = Field(0.6, ge=0, description="lab seconds of each window not measured")
    every_s: float = Field(0.1, gt=0, description="lab seconds between samples")
    command_s: float = Field(0.15, gt=0, description="lab seconds each message is broadcast")
    rounds: int = Field(3, ge=1, le=10, description="refining rounds with the program")
    probe_units: int = Field(3, ge=0, le=20, description="imbalance of a round's drives")
    turn_tolerance: float = Field(0.025, gt=0, description="pivot rate error to stop at")
    speed_tolerance: float = Field(0.025, gt=0, description="speed error to stop at")
    drift_tolerance_deg_10cm: float = Field(0.5, gt=0, description="drift to stop at")
    arena_mm: tuple[float, float] | None = Field(
        None,
        description="arena width and height (mm, centred): motions against a wall are left out",
    )

    @property
    def limit(self) -> int:
        """The highest motor value the calibration may use."""
        return 255 if self.force else MOTOR_SAFE_MAX

    @model_validator(mode="after")
    def _within_limit(self) -> MotorOptions:
        values = [*self.sweep_turn, *(v for pair in self.sweep_straight for v in pair)]
        if any(not 0 <= v <= 255 for v in values):
            raise ValueError("sweep values are motor values, 0..255")
        if max(values) > self.limit:
            raise ValueError(
                f"a sweep value of {max(values)} is above kilolib's safe limit "
                f"{MOTOR_SAFE_MAX}; give force to use it"
            )
        return self

    def plan_s(self, robots: int) -> float:
        """Lab seconds the calibration takes at most."""
        turn, straight = self.command_s + self.turn_s, self.command_s + self.straight_s
        steps = 2 * len(self.sweep_turn) + len(self.sweep_straight)
        sweep = steps * (self.command_s + self.sweep_s)
        checks = 4 * turn + 2 * straight
        writes = (2 * self.rounds + 1) * robots * self.command_s
        homing = 2 * HOMING_PLAN_S
        return sweep + writes + (self.rounds + 1) * checks + homing + 5 * self.command_s


@dataclass(frozen=True)
class MotorResult:
    """Per robot (order of ``uids``): the values written (turn_left, turn_right,
    straight_left, straight_right; NaN where none), the verified figures, the errors against
    the targets and which robots reach every target."""

    uids: np.ndarray
    values: np.ndarray  # (robots, 4)
    measured: dict[str, np.ndarray]  # left_deg_s, right_deg_s, speed_mm_s, drift_deg_10cm
    errors: dict[str, np.ndarray]  # left_pct, right_pct, speed_pct (signed), drift_deg_10cm
    reachable: np.ndarray  # (robots,) bool
    curves: dict[str, object]  # "left", "right": PivotCurve; "straight": StraightCurve
    lab_s: float
    spread_before_pct: float
    problems: tuple[str, ...] = field(default=())

    def within(self, share: float, drift_deg_10cm: float) -> np.ndarray:
        """(robots,) whether every error is within ``share`` and the drift within its bound."""
        pct = 100 * share
        e = self.errors
        return (
            (np.abs(e["left_pct"]) <= pct)
            & (np.abs(e["right_pct"]) <= pct)
            & (np.abs(e["speed_pct"]) <= pct)
            & (np.abs(e["drift_deg_10cm"]) <= drift_deg_10cm)
        )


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
    run = _Run(backend, uids, session, options, program)
    run.sweep()
    curves = run.refine() if place is None else run.refine_stock(place)
    measured = run.verify()
    run.finish()
    result = run.result(curves, measured, backend.clock.now() - started)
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


class _Run:
    """One calibration: the backend, the robots, the record of every step."""

    def __init__(self, backend, uids, session, options, program) -> None:
        self.backend, self.uids, self.session, self.options = backend, uids, session, options
        self.program = program
        self.record = self._resumed()
        self.problems: list[str] = []

    # ----- the record --------------------------------------------------------------------
    def _resumed(self) -> dict:
        fresh = {
            "uids": self.uids.tolist(),
            "options": self.options.model_dump(mode="json"),
            "steps": {},
            "sequence": 0,
        }
        record = self.session.folder.load(RECORD)
        if record is None:
            return fresh
        if record.get("uids") != fresh["uids"] or record.get("options") != fresh["options"]:
            self.session.note(f"{RECORD}: made for other robots or options; starting anew")
            return fresh
        self.session.note(f"resuming: {len(record['steps'])} steps already measured")
        return record

    def _save(self) -> None:
        self.session.folder.save(RECORD, self.record)

    def _sequence(self) -> int:
        self.record["sequence"] = (self.record["sequence"] + 1) % 256
        return self.record["sequence"]

    # ----- measuring -----------------------------------------------------------------------
    def _measure(self, name: str, motion: str, values: np.ndarray, start, duration: float) -> None:
        """Step ``name``: ``start()`` sets every robot moving with ``values`` (robots, 2)
        (left, right), then the camera watches for ``duration`` lab s; kept in the record."""
        o = self.options
        if name not in self.record["steps"]:
            self.session.check_cancel()
            start()
            tracks = tr.record(self.backend, duration, o.every_s, self.uids, o.settle_s)
            figures = _figures(tracks, motion, o.arena_mm)
            step = {"motion": motion, "left": values[:, 0], "right": values[:, 1], **figures}
            step["measured_s"] = float(tracks.t_s[-1] - tracks.t_s[0]) if tracks.t_s.size else 0.0
            self.record["steps"][name] = {
                k: _json(v) if k != "motion" else v for k, v in step.items()
            }
            self._save()
        self.session.advance(o.command_s + duration, name)

    def sweep(self) -> None:
        """The stock CALIB sweep: every robot with the same values (after noting where each
        robot starts: its home, where it is driven back later)."""
        o, n = self.options, self.uids.size
        if "home" not in self.record:
            self.backend.pause(o.command_s)
            x, y, _ = poses_now(self.backend, self.uids)
            self.record["home"] = _json(np.column_stack([x, y]))
            self._save()
        payloads = {
            "left": [(v, calib_turn_left(v), (v, 0)) for v in o.sweep_turn],
            "right": [(v, calib_turn_right(v), (0, v)) for v in o.sweep_turn],
            "straight": [(p, calib_straight(*p), p) for p in o.sweep_straight],
        }
        for motion, k in _sweep_order(len(o.sweep_turn), len(o.sweep_straight)):
            value, payload, pair = payloads[motion][k]
            label = value if motion != "straight" else f"{pair[0]}-{pair[1]}"
            values = np.tile(np.array(pair, float), (n, 1))
            self._measure(
                f"sweep-{motion}-{label}",
                motion,
                values,
                lambda p=payload: self.backend.calibrate(p, o.command_s),
                o.sweep_s,
            )
        self.backend.pause(o.command_s)

    def refine(self) -> dict[str, object]:
        """Write, check and refit with the calibration program until every robot is within
        the tolerances (or the rounds are used up), then write the values the last fit
        chooses; returns the curves fitted near them."""
        o = self.options
        if not self.record.get("uploaded"):
            self.session.check_cancel()
            self.backend.upload(self.program)
            self.record["uploaded"] = True
            self._save()
        self.backend.run(o.command_s)
        self.session.advance(o.command_s, "calibration program running")
        self._home("after-sweep", self._fit(None), self._choose(self._fit(None), None, ""))
        centre = in_use = None  # the values chosen last; what the robots run now
        round_ = 0
        while round_ < o.rounds:
            round_ += 1
            chosen = self._choose(self._fit(centre), centre, f"round-{round_ - 1}")
            in_use = self._round(round_, chosen, in_use)
            centre = np.where(np.isnan(in_use), np.nan, chosen)
            if self._within(f"round-{round_}").all():
                break
        final = self._choose(self._fit(centre), centre, f"round-{round_}", reach=0.0)
        self._final_values = self._write("final", final, in_use)
        curves = self._fit(self._final_values)
        self._home("before-verify", curves, self._final_values)
        return curves

    def refine_stock(self, place: Callable[[int | None], None]) -> dict[str, object]:
        """Refine and SAVE every robot alone under the OHC with the stock CALIB modes, then
        upload the calibration program (for homing and the verification)."""
        o = self.options
        chosen = self._choose(self._fit(None), None, "")
        final = np.full_like(chosen, np.nan)
        for row, uid in enumerate(self.uids.tolist()):
            key = f"stock-{uid}-saved"
            if key not in self.record["steps"]:
                self.session.check_cancel()
                place(uid)
                final[row] = self._refine_one(row, uid, chosen)
                self._save_stock(uid, final[row])
                self.record["steps"][key] = {"motion": "save", "values": _json(final[row])}
                self._save()
            final[row] = _arrays(self.record["steps"][key])["values"]
        place(None)
        if not self.record.get("uploaded"):
            self.backend.upload(self.program)
            self.record["uploaded"] = True
            self._save()
        self.backend.run(o.command_s)
        self._final_values = final
        curves = self._fit(final)
        self._home("before-verify", curves, final)
        return curves

    def _refine_one(self, row: int, uid: int, chosen: np.ndarray) -> np.ndarray:
        """Rounds of stock motions for robot ``row`` alone; the values (4,) to save."""
        o = self.options
        centre = np.full_like(chosen, np.nan)
        centre[row] = chosen[row]
        for round_ in range(1, o.rounds + 1):
            prefix = f"stock-{uid}-{round_}"
            across = round_ % 2 == 1
            for suffix, motion in CHECK_SEQUENCE:
                values = centre
                if motion == "straight":
                    values = self._probe(centre, 1 if suffix.endswith("a") else -1, across)
                self._stock_motion(f"{prefix}-{suffix}", motion, values, row)
            if self._within(prefix)[row]:
                break
            centre[row] = self._choose(self._fit(centre), centre, prefix)[row]
        return self._choose(self._fit(centre), centre, f"stock-{uid}-{o.rounds}", 0.0)[row]

    def _stock_motion(self, name: str, motion: str, values: np.ndarray, row: int) -> None:
        """One stock CALIB motion of robot ``row`` (alone in range) with its ``values``."""
        o = self.options
        v = values[row]
        payload = {
            "left": lambda: calib_turn_left(int(v[0])),
            "right": lambda: calib_turn_right(int(v[1])),
            "straight": lambda: calib_straight(int(v[2]), int(v[3])),
        }[motion]
        pair = np.full((self.uids.size, 2), np.nan)
        pair[row] = {"left": (v[0], 0), "right": (0, v[1]), "straight": (v[2], v[3])}[motion]
        duration = o.straight_s if motion == "straight" else o.turn_s
        self._measure(
            name, motion, pair, lambda: self.backend.calibrate(payload(), o.command_s), duration
        )

    def _save_stock(self, uid: int, values: np.ndarray) -> None:
        """CALIB test modes with the robot's values, its uid, then SAVE (kilolib's way)."""
        o = self.options
        if np.isnan(values).any():
            self.session.note(f"robot {uid}: no values to save (it never moved cleanly)")
            return
        tl, tr_, sl, sr = (int(v) for v in values)
        for payload in (
            calib_turn_left(tl),
            calib_turn_right(tr_),
            calib_straight(sl, sr),
            calib_uid(uid),
            calib_save(),
        ):
            self.backend.calibrate(payload, o.command_s)

    def _home(self, name: str, curves: dict[str, object], values: np.ndarray) -> None:
        """Drive the robots back near where they started (see ``homing``); once per name."""
        o = self.options
        key = f"home-{name}"
        if key not in self.record["steps"]:
            self.session.check_cancel()
            rows = np.arange(self.uids.size)
            rates = np.column_stack(
                [curves[m].rate(values[:, k]) for k, m in enumerate(("left", "right"))]
            )
            speed, _ = curves["straight"].predict(values[:, 2], values[:, 3])
            plan = HomingPlan(values[:, :2], rates, values[:, 2:4], speed)
            home = _arrays({"values": self.record["home"]})["values"]
            away = go_home(self.backend, self.uids, home, plan, self._sequence, o.command_s)
            self.record["steps"][key] = {"motion": "home", "values": _json(away[rows])}
            self._save()
        self.session.advance(HOMING_PLAN_S, f"homing {name}")

    def _round(self, round_: int, chosen: np.ndarray, in_use: np.ndarray | None) -> np.ndarray:
        """One round of checks about the ``chosen`` values: the two straight drives run
        ``probe_units`` to either side of the chosen pair, across it (imbalance) in odd
        rounds and along it (the mean) in even ones, so the rounds measure how each robot's
        drift and speed change both ways; the pivots run the chosen values. Returns the
        values in use after it."""
        prefix = f"round-{round_}"
        across = round_ % 2 == 1  # odd rounds probe the imbalance, even ones the mean value
        in_use = self._write(f"{prefix}-plus", self._probe(chosen, +1, across), in_use)
        for suffix, motion in CHECK_SEQUENCE:
            if suffix == "straight-b":
                minus = self._probe(chosen, -1, across)
                in_use = self._write(f"{prefix}-minus", minus, in_use)
            self._check(f"{prefix}-{suffix}", motion, in_use)
        return in_use

    def _probe(self, chosen: np.ndarray, side: int, across: bool) -> np.ndarray:
        """``chosen`` with the straight pair shifted by ``side * probe_units``: in opposite
        directions (imbalance) when ``across``, else both the same way (the mean value)."""
        o = self.options
        low, high = (
            np.nan_to_num(a, nan=v) for a, v in zip(self._working, (1, o.limit), strict=True)
        )
        probed = chosen.copy()
        probed[:, 2] = np.clip(chosen[:, 2] + side * o.probe_units, low[:, 0], high[:, 0])
        right = -side if across else side
        probed[:, 3] = np.clip(chosen[:, 3] + right * o.probe_units, low[:, 1], high[:, 1])
        return probed

    def _write(self, name: str, values: np.ndarray, previous: np.ndarray | None) -> np.ndarray:
        """Addressed WriteMotors for every robot whose values (robots, 4) are complete and
        differ from ``previous``; the values in use after it (NaN where not known: a robot
        never written runs its own), the record's when done before."""
        o = self.options
        key = f"{name}-write"
        if key in self.record["steps"]:
            values = _arrays(self.record["steps"][key])["values"]
        else:
            self.session.check_cancel()
            changed = _changed(values, previous)
            for uid, row in zip(self.uids[changed], values[changed], strict=True):
                command = WriteMotors(int(uid), self._sequence(), *(int(v) for v in row))
                self.backend.send_message(CALIBRATION_TYPE, command.to_message().data, o.command_s)
            before = np.full_like(values, np.nan) if previous is None else previous
            values = np.where(changed[:, None], values, before)
            self.record["steps"][key] = {"motion": "write", "values": _json(values)}
            self._save()
        self.session.advance(self.uids.size * o.command_s, f"{name}: writing")
        return values

    def _checks(self, prefix: str, values: np.ndarray) -> None:
        """The round of motion checks (CHECK_SEQUENCE) with every robot's own values."""
        for suffix, motion in CHECK_SEQUENCE:
            self._check(f"{prefix}-{suffix}", motion, values)

    def _check(self, name: str, motion: str, values: np.ndarray) -> None:
        """A motion check: every robot moves with its own values."""
        o = self.options
        duration = o.straight_s if motion == "straight" else o.turn_s
        ticks = math.ceil((duration + 2 * o.command_s) * TICKS_PER_SECOND)
        pair = {
            "left": values[:, [0]] * [1, 0],
            "right": values[:, [1]] * [0, 1],
            "straight": values[:, 2:4],
        }[motion]

        def start() -> None:
            check = MotionCheck(EVERY_ROBOT, self._sequence(), CHECKS[motion], ticks)
            self.backend.send_message(CALIBRATION_TYPE, check.to_message().data, o.command_s)

        self._measure(name, motion, pair, start, duration)

    def _check_figures(self, prefix: str) -> dict[str, np.ndarray] | None:
        """A round's figures per robot: pivot rates, mean speed and drift of its two drives."""
        steps = self.record["steps"]
        if any(f"{prefix}-{suffix}" not in steps for suffix, _ in CHECK_SEQUENCE):
            return None
        got = {suffix: _arrays(steps[f"{prefix}-{suffix}"]) for suffix, _ in CHECK_SEQUENCE}

        def mean(motion: str, key: str) -> np.ndarray:
            """The two motions' mean, or the one measured (the other disturbed)."""
            return column_mean(np.stack([got[f"{motion}-a"][key], got[f"{motion}-b"][key]]))

        speed = mean("straight", "speed_mm_s")
        with np.errstate(all="ignore"):
            drift_10cm = mean("straight", "drift_deg_s") / speed * 100.0
        return {
            "left_deg_s": mean("left", "rate_deg_s"),
            "right_deg_s": mean("right", "rate_deg_s"),
            "speed_mm_s": speed,
            "drift_deg_10cm": drift_10cm,
        }

    def verify(self) -> dict[str, np.ndarray]:
        """RESET (robots reload their EEPROM), RUN, and measure the motion checks again."""
        o = self.options
        if self._check_figures("verify") is None:
            self.backend.reset(o.command_s)
            self.backend.run(o.command_s)
        self.session.advance(2 * o.command_s, "verify: reset and run")
        self._checks("verify", self._final_values)
        return self._check_figures("verify")

    def finish(self) -> None:
        """Stop every motion and leave the robots paused."""
        o = self.options
        stop = StopMotion(EVERY_ROBOT, self._sequence())
        self.backend.send_message(CALIBRATION_TYPE, stop.to_message().data, o.command_s)
        self.backend.pause(o.command_s)
        self._save()
        self.session.advance(2 * o.command_s, "stopped")

    # ----- fitting and choosing ---------------------------------------------------------------
    def _points(self, motion: str, prefix: str | None = None) -> dict[str, np.ndarray]:
        """Every measured step of ``motion`` stacked (steps, robots)."""
        steps = [
            _arrays(s)
            for name, s in self.record["steps"].items()
            if s["motion"] == motion and (prefix is None or name.startswith(prefix))
        ]
        if not steps:
            return {}
        points = {k: np.stack([s[k] for s in steps]) for k in ("left", "right", *FIGURES)}
        # A heading rate's error falls with the cube of the time watched: weigh by it.
        reference = self.options.straight_s if motion == "straight" else self.options.turn_s
        looked = np.array([s["measured_s"] for s in steps])
        points["quality"] = (np.clip(looked / reference, 0.0, 1.0) ** 3)[:, None]
        return points

    def _fit(self, previous: np.ndarray | None) -> dict[str, object]:
        """Curves from every point so far, weighted near ``previous`` values if given."""
        curves: dict[str, object] = {}
        for motion, column in (("left", 0), ("right", 1)):
            p = self._points(motion)
            value = p[motion]
            use = self._clean_pivots(p, motion)
            centre = None if previous is None else previous[:, column]
            curves[motion] = mm.fit_pivot(value, p["rate_deg_s"], use, centre, p["quality"])
        p = self._points("straight")
        use = self._clean_straights(p)
        centre = None if previous is None else previous[:, 2:4]
        curves["straight"] = mm.fit_straight(
            p["left"], p["right"], p["speed_mm_s"], p["drift_deg_s"], use, centre, p["quality"]
        )
        return curves

    @staticmethod
    def _clean_pivots(p: dict[str, np.ndarray], motion: str) -> np.ndarray:
        use = mm.clean_pivots(p["rate_deg_s"], p["circle_deg_s"], p["radius_mm"])
        return use & np.isfinite(p[motion])

    @staticmethod
    def _clean_straights(p: dict[str, np.ndarray]) -> np.ndarray:
        use = mm.clean_straights(p["speed_mm_s"], p["drift_deg_s"])
        return use & np.isfinite(p["left"]) & np.isfinite(p["right"])

    def _choose(self, curves, previous, last_round: str, reach: float = mm.REACH) -> np.ndarray:
        """Whole values (robots, 4) for the targets, or a step towards one out of reach of
        what was measured so far (a probing pair where no straight plane fits yet); NaN for
        a robot that never moved. A robot within the tolerances in ``last_round`` keeps its
        values."""
        o = self.options
        out = np.full((self.uids.size, 4), np.nan)
        for motion, column in (("left", 0), ("right", 1)):
            chosen = mm.choose_pivot(curves[motion], o.turn_deg_s, o.limit, reach).values
            p = self._points(motion)
            value = p[motion]
            use = self._clean_pivots(p, motion)
            probe = mm.probe_pivot(value, p["rate_deg_s"], use, o.turn_deg_s)
            probe = np.where((probe >= 1) & (probe <= o.limit), probe, np.nan)
            out[:, column] = np.where(curves[motion].points >= 2, chosen, probe)
        self._working = _working(curves)
        choice = mm.choose_straight(
            curves["straight"],
            o.speed_mm_s,
            o.limit,
            o.speed_tolerance,
            o.drift_tolerance_deg_10cm,
            self._working,
            reach,
        )
        p = self._points("straight")
        use = self._clean_straights(p)
        probe = mm.probe_straight(p["left"], p["right"], p["speed_mm_s"], use, o.speed_mm_s)
        probe = np.where((probe >= 1) & (probe <= o.limit), probe, np.nan)
        unfitted = (curves["straight"].points < 3)[:, None] | np.isnan(choice.values)
        out[:, 2:4] = np.where(unfitted, probe, choice.values)
        if previous is not None:
            keep = self._within(last_round) | np.isnan(out).any(axis=1)
            out[keep] = previous[keep]
        return out

    def _within(self, prefix: str) -> np.ndarray:
        """(robots,) whether a round's checks were all within the tolerances."""
        o = self.options
        figures = self._check_figures(prefix)
        if figures is None:
            return np.zeros(self.uids.size, bool)
        t, v = o.turn_deg_s, o.speed_mm_s
        with np.errstate(all="ignore"):
            return (
                (np.abs(figures["left_deg_s"] - t) <= o.turn_tolerance * t)
                & (np.abs(figures["right_deg_s"] - t) <= o.turn_tolerance * t)
                & (np.abs(figures["speed_mm_s"] - v) <= o.speed_tolerance * v)
                & (np.abs(figures["drift_deg_10cm"]) <= o.drift_tolerance_deg_10cm)
            )

    # ----- the result ---------------------------------------------------------------------
    def result(self, curves, measured, lab_s: float) -> MotorResult:
        o = self.options
        values = self._final_values
        with np.errstate(all="ignore"):
            errors = {
                "left_pct": 100 * (measured["left_deg_s"] / o.turn_deg_s - 1),
                "right_pct": 100 * (measured["right_deg_s"] / o.turn_deg_s - 1),
                "speed_pct": 100 * (measured["speed_mm_s"] / o.speed_mm_s - 1),
                "drift_deg_10cm": measured["drift_deg_10cm"],
            }
        reachable = np.ones(self.uids.size, bool)
        for motion, target in (("left", o.turn_deg_s), ("right", o.turn_deg_s)):
            choice = mm.choose_pivot(curves[motion], target, o.limit)
            reachable &= choice.reachable
            self._report_unreachable(motion, choice.reachable, curves[motion], target)
        straight = mm.choose_straight(
            curves["straight"], o.speed_mm_s, o.limit, o.speed_tolerance, o.drift_tolerance_deg_10cm
        )
        reachable &= straight.reachable
        for uid in self.uids[~straight.reachable]:
            self.problems.append(
                f"robot {uid}: no straight pair reaches {o.speed_mm_s:g} mm/s without drift "
                f"within the values measured (limit {o.limit})"
            )
        for uid in self.uids[np.isnan(measured["speed_mm_s"]) | np.isnan(measured["left_deg_s"])]:
            self.problems.append(f"robot {uid}: not measured in the verification (left the view?)")
        for problem in self.problems:
            self.session.note(problem)
        return MotorResult(
            uids=self.uids,
            values=values,
            measured=measured,
            errors=errors,
            reachable=reachable,
            curves=curves,
            lab_s=lab_s,
            spread_before_pct=self.spread_before_pct(),
            problems=tuple(self.problems),
        )

    def _report_unreachable(self, motion, reachable, curve, target) -> None:
        for row in np.flatnonzero(~reachable):
            uid = self.uids[row]
            if curve.points[row] < 2:
                self.problems.append(f"robot {uid}: did not pivot {motion} cleanly at any value")
                continue
            ends = curve.intercept[row] + curve.slope[row] * np.array(
                [curve.low[row], curve.high[row]]
            )
            self.problems.append(
                f"robot {uid}: pivots {motion} at {np.nanmin(ends):.1f}..{np.nanmax(ends):.1f} "
                f"deg/s over the values measured; {target:g} deg/s is out of its reach"
            )

    def spread_before_pct(self) -> float:
        """How far apart the robots were at the sweep's middle values: the largest of the
        three motions' (max - min) / median of pivot rate or speed, percent."""
        o = self.options
        spreads = []
        middle_turn = o.sweep_turn[len(o.sweep_turn) // 2]
        middle_pair = o.sweep_straight[(len(o.sweep_straight) - 1) // 2]
        names = (
            (f"sweep-left-{middle_turn}", "rate_deg_s"),
            (f"sweep-right-{middle_turn}", "rate_deg_s"),
            (f"sweep-straight-{middle_pair[0]}-{middle_pair[1]}", "speed_mm_s"),
        )
        for name, key in names:
            figure = _arrays(self.record["steps"][name])[key]
            figure = figure[np.isfinite(figure)]
            if figure.size >= 2 and np.median(figure) > 0:
                spreads.append(100 * np.ptp(figure) / np.median(figure))
        return float(max(spreads)) if spreads else float("nan")


def _sweep_order(turns: int, straights: int) -> list[tuple[str, int]]:
    """The sweep's steps: every left pivot in a row (pivoting about one leg keeps a robot
    within a body's width of where it began), then the drives, each after a right pivot so
    that they head different ways, then the remaining right pivots."""
    order = [("left", k) for k in range(turns)]
    for k in range(max(turns, straights)):
        if k < straights:
            order.append(("straight", k))
        if k < turns:
            order.append(("right", k))
    return order


def _working(curves: dict[str, object]) -> tuple[np.ndarray, np.ndarray]:
    """Each motor's working range (low, high), each (robots, 2) for left and right: the
    values at which it pivoted the robot cleanly, a little widened (NaN: not known)."""
    left, right = curves["left"], curves["right"]
    low = np.stack([left.low, right.low], axis=1) - WORKING_MARGIN
    high = np.stack([left.high, right.high], axis=1) + WORKING_MARGIN
    return low, high


def _changed(values: np.ndarray, previous: np.ndarray | None) -> np.ndarray:
    """(robots,) rows of ``values`` to write: complete, and new or different."""
    complete = ~np.isnan(values).any(axis=1)
    if previous is None:
        return complete
    return complete & ~np.all(values == previous, axis=1)


def _figures(
    tracks: tr.Tracks, motion: str, arena_mm: tuple[float, float] | None
) -> dict[str, np.ndarray]:
    """The figures of one step, per robot; NaN where the robot was not measurable (not seen
    enough, so close to another robot that one may have pushed the other, or at a wall)."""
    ok = tracks.measurable & ~tr.crowded(tracks, CONTACT_MM)
    if arena_mm is not None:
        ok &= ~tr.near_walls(tracks, arena_mm[0] / 2, arena_mm[1] / 2, WALL_MM)
    rate = np.degrees(tr.heading_rate(tracks))
    circle = tr.circle_fit(tracks)
    sign = -1.0 if motion == "right" else 1.0
    figures = {
        "rate_deg_s": sign * rate,
        "circle_deg_s": sign * np.degrees(circle.rate_rad_s),
        "radius_mm": circle.radius_mm,
        "speed_mm_s": tr.speed(tracks),
        "drift_deg_s": np.degrees(tr.straight_heading_rate(tracks))
        if motion == "straight"
        else rate,
    }
    return {k: np.where(ok, v, np.nan) for k, v in figures.items()}


def _json(array: np.ndarray) -> list:
    """A NaN-safe JSON list (None for NaN)."""
    a = np.asarray(array, float)
    return np.where(np.isfinite(a), a, None).tolist()


def _arrays(step: dict) -> dict[str, np.ndarray]:
    """A stored step's lists as float arrays (None -> NaN)."""
    arrays: dict = {
        k: np.array(step[k], dtype=float)
        for k in ("left", "right", "values", *FIGURES)
        if k in step
    }
    return arrays | {k: step[k] for k in ("motion", "measured_s") if k in step}

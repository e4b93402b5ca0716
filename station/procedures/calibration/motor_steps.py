"""The steps of a motor calibration on the swarm: the stock sweep, the program's rounds of
writes and motion checks, the stock refinement robot by robot, homing and the verification.

Each step drives the swarm through the Backend, watches it with the camera and keeps what it
measured in the record (``motor_record``) before the next one, so a resumed calibration skips
every step already measured; the values each step runs come from ``motor_choice``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ohc_protocol.calib import (
    calib_save,
    calib_straight,
    calib_turn_left,
    calib_turn_right,
    calib_uid,
)
from ohc_protocol.calibration_program import (
    CALIBRATION_TYPE,
    EVERY_ROBOT,
    MotionCheck,
    StopMotion,
    WriteMotors,
)
from ohc_protocol.kilolib import TICKS_PER_SECOND
from ohc_protocol.program import Program
from station.backend import Backend
from station.procedures.calibration import tracks as tr
from station.procedures.calibration.homing import HomingPlan, go_home, poses_now
from station.procedures.calibration.motor_choice import (
    Ranges,
    choose_values,
    fit_curves,
    within_tolerances,
)
from station.procedures.calibration.motor_plan import (
    CHECK_SEQUENCE,
    CHECKS,
    CONTACT_MM,
    HOMING_PLAN_S,
    WALL_MM,
)
from station.procedures.calibration.motor_record import MotorRecord, from_json, to_json
from station.procedures.calibration.preflight import (
    check_frame_rate,
    check_placement,
    check_window,
    robots_running,
)


class MotorSteps:
    """The steps of one calibration of the robots ``record.uids`` on ``backend``."""

    def __init__(self, backend: Backend, record: MotorRecord, program: Program) -> None:
        self.backend, self.record, self.program = backend, record, program
        self.session, self.uids, self.options = record.session, record.uids, record.options
        self.final_values: np.ndarray | None = None  # (robots, 4) the values written last
        self._working: Ranges | None = None  # the motors' working ranges, as chosen last

    # ----- measuring -----------------------------------------------------------------------
    def _measure(self, name: str, motion: str, values: np.ndarray, start, duration: float) -> None:
        """Step ``name``: ``start()`` sets every robot moving with ``values`` (robots, 2)
        (left, right), then the camera watches for ``duration`` lab s; kept in the record."""
        o = self.options
        if name not in self.record.steps:
            self.session.check_cancel()
            start()
            tracks = tr.record(self.backend, duration, o.every_s, self.uids, o.settle_s)
            check_window(self.backend, tracks, duration - o.settle_s, name)
            figures = step_figures(tracks, motion, o.arena_mm)
            step = {"motion": motion, "left": values[:, 0], "right": values[:, 1], **figures}
            step["measured_s"] = float(tracks.t_s[-1] - tracks.t_s[0]) if tracks.t_s.size else 0.0
            self.record.put(name, step)
        self.session.advance(o.command_s + duration, name)

    def _choose(self, curves, previous, last_round: str, **reach) -> np.ndarray:
        """The values to run next (``motor_choice.choose_values``), keeping the working ranges
        the probes stay within."""
        values, self._working = choose_values(self.record, curves, previous, last_round, **reach)
        return values

    def sweep(self) -> None:
        """The stock CALIB sweep: every robot with the same values (after noting where each
        robot starts: its home, where it is driven back later)."""
        o, n = self.options, self.uids.size
        if "home" not in self.record.data:
            self.backend.pause(o.command_s)
            check_frame_rate(self.backend, self.uids, o.shortest_window_s)
            x, y, _ = poses_now(self.backend, self.uids)
            check_placement(self.backend, self.uids, x, y, o.spacing_mm, o.arena_mm)
            self.record.data["home"] = to_json(np.column_stack([x, y]))
            self.record.save()
        payloads = {
            "left": [(v, calib_turn_left(v), (v, 0)) for v in o.sweep_turn],
            "right": [(v, calib_turn_right(v), (0, v)) for v in o.sweep_turn],
            "straight": [(p, calib_straight(*p), p) for p in o.sweep_straight],
        }
        for motion, k in sweep_order(len(o.sweep_turn), len(o.sweep_straight)):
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

    @property
    def running(self) -> set[int]:
        """The robots seen to run the calibration program (after ``ensure_running``)."""
        return set(self.record.data.get("running", []))

    def ensure_running(self) -> None:
        """Upload the calibration program and RUN it until every robot answers an addressed
        drive (``preflight.robots_running``), uploading again to the end of the attempts;
        the robots that answered are kept in the record."""
        o = self.options
        if "running" in self.record.data:
            self.backend.run(o.command_s)
            return
        running: set[int] = set()
        value = o.sweep_straight[(len(o.sweep_straight) - 1) // 2][0]
        for attempt in range(1, o.upload_attempts + 1):
            self.session.check_cancel()
            self.backend.upload(self.program)
            self.backend.run(o.command_s)
            pending = set(self.uids.tolist()) - running
            running |= robots_running(
                self.backend,
                pending,
                value=value,
                command_s=o.command_s,
                next_sequence=self.record.next_sequence,
            )
            missing = sorted(set(self.uids.tolist()) - running)
            if not missing:
                break
            again = "uploading again" if attempt < o.upload_attempts else "giving up on them"
            self.session.note(
                f"robots {', '.join(map(str, missing))} do not run the calibration program "
                f"after upload {attempt} of {o.upload_attempts}: {again}"
            )
        self.record.data["running"] = sorted(running)
        self.record.save()

    def refine(self) -> dict[str, object]:
        """Write, check and refit with the calibration program until every robot is within
        the tolerances (or the rounds are used up), then write the values the last fit
        chooses; returns the curves fitted near them."""
        o = self.options
        self.ensure_running()
        self.session.advance(o.command_s, "calibration program running")
        first = fit_curves(self.record, None)
        self._home("after-sweep", first, self._choose(first, None, ""))
        centre = in_use = None  # the values chosen last; what the robots run now
        round_ = 0
        while round_ < o.rounds:
            round_ += 1
            chosen = self._choose(fit_curves(self.record, centre), centre, f"round-{round_ - 1}")
            in_use = self._round(round_, chosen, in_use)
            centre = np.where(np.isnan(in_use), np.nan, chosen)
            if within_tolerances(self.record, f"round-{round_}").all():
                break
        final = self._choose(fit_curves(self.record, centre), centre, f"round-{round_}", reach=0.0)
        self.final_values = self._write("final", final, in_use)
        curves = fit_curves(self.record, self.final_values)
        self._home("before-verify", curves, self.final_values)
        return curves

    def refine_stock(self, place: Callable[[int | None], None]) -> dict[str, object]:
        """Refine and SAVE every robot alone under the OHC with the stock CALIB modes, then
        upload the calibration program (for homing and the verification)."""
        chosen = self._choose(fit_curves(self.record, None), None, "")
        final = np.full_like(chosen, np.nan)
        for row, uid in enumerate(self.uids.tolist()):
            key = f"stock-{uid}-saved"
            if key not in self.record.steps:
                self.session.check_cancel()
                place(uid)
                final[row] = self._refine_one(row, uid, chosen)
                self._save_stock(uid, final[row])
                self.record.put(key, {"motion": "save", "values": final[row]})
            final[row] = self.record.step(key)["values"]
        place(None)
        self.ensure_running()
        self.final_values = final
        curves = fit_curves(self.record, final)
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
            if within_tolerances(self.record, prefix)[row]:
                break
            centre[row] = self._choose(fit_curves(self.record, centre), centre, prefix)[row]
        last = f"stock-{uid}-{o.rounds}"
        return self._choose(fit_curves(self.record, centre), centre, last, reach=0.0)[row]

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
        if key not in self.record.steps:
            self.session.check_cancel()
            rows = np.arange(self.uids.size)
            rates = np.column_stack(
                [curves[m].rate(values[:, k]) for k, m in enumerate(("left", "right"))]
            )
            speed, _ = curves["straight"].predict(values[:, 2], values[:, 3])
            plan = HomingPlan(values[:, :2], rates, values[:, 2:4], speed)
            home = from_json({"values": self.record.data["home"]})["values"]
            sequence = self.record.next_sequence
            away = go_home(self.backend, self.uids, home, plan, sequence, o.command_s)
            self.record.put(key, {"motion": "home", "values": away[rows]})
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
        if key in self.record.steps:
            values = self.record.step(key)["values"]
        else:
            self.session.check_cancel()
            changed = changed_rows(values, previous)
            for uid, row in zip(self.uids[changed], values[changed], strict=True):
                command = WriteMotors(int(uid), self.record.next_sequence(), *(int(v) for v in row))
                self.backend.send_message(CALIBRATION_TYPE, command.to_message().data, o.command_s)
            before = np.full_like(values, np.nan) if previous is None else previous
            values = np.where(changed[:, None], values, before)
            self.record.put(key, {"motion": "write", "values": values})
        self.session.advance(self.uids.size * o.command_s, f"{name}: writing")
        return values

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
            check = MotionCheck(EVERY_ROBOT, self.record.next_sequence(), CHECKS[motion], ticks)
            self.backend.send_message(CALIBRATION_TYPE, check.to_message().data, o.command_s)

        self._measure(name, motion, pair, start, duration)

    def verify(self) -> dict[str, np.ndarray]:
        """RESET (robots reload their EEPROM), RUN, and measure the motion checks again."""
        o = self.options
        if self.record.check_figures("verify") is None:
            self.backend.reset(o.command_s)
            self.backend.run(o.command_s)
        self.session.advance(2 * o.command_s, "verify: reset and run")
        for suffix, motion in CHECK_SEQUENCE:
            self._check(f"verify-{suffix}", motion, self.final_values)
        return self.record.check_figures("verify")

    def finish(self) -> None:
        """Stop every motion and leave the robots paused."""
        o = self.options
        stop = StopMotion(EVERY_ROBOT, self.record.next_sequence())
        self.backend.send_message(CALIBRATION_TYPE, stop.to_message().data, o.command_s)
        self.backend.pause(o.command_s)
        self.record.save()
        self.session.advance(2 * o.command_s, "stopped")


def sweep_order(turns: int, straights: int) -> list[tuple[str, int]]:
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


def changed_rows(values: np.ndarray, previous: np.ndarray | None) -> np.ndarray:
    """(robots,) rows of ``values`` to write: complete, and new or different."""
    complete = ~np.isnan(values).any(axis=1)
    if previous is None:
        return complete
    return complete & ~np.all(values == previous, axis=1)


def step_figures(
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

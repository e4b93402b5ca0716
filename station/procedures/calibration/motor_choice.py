"""Fitting and choosing a motor calibration's values from its record, and judging the result.

Pure functions of the record's measurements: per-robot curves fitted to every point so far
(``calibration.motor_models``), whole motor values chosen for the targets (or a probing step
towards a target out of reach), whether a round was within the tolerances, and the verified
result's errors, reach and problems.
"""

from __future__ import annotations

import numpy as np

from calibration import motor_models as mm
from station.procedures.calibration.motor_plan import (
    WORKING_MARGIN,
    MotorOptions,
    MotorResult,
)
from station.procedures.calibration.motor_record import MotorRecord

Ranges = tuple[np.ndarray, np.ndarray]  # low, high: each (robots, 2) for left and right


def fit_curves(record: MotorRecord, previous: np.ndarray | None) -> dict[str, object]:
    """Curves from every point so far, weighted near ``previous`` values (robots, 4) if given."""
    curves: dict[str, object] = {}
    for motion, column in (("left", 0), ("right", 1)):
        p = record.points(motion)
        use = clean_pivots(p, motion)
        centre = None if previous is None else previous[:, column]
        curves[motion] = mm.fit_pivot(p[motion], p["rate_deg_s"], use, centre, p["quality"])
    p = record.points("straight")
    use = clean_straights(p)
    centre = None if previous is None else previous[:, 2:4]
    curves["straight"] = mm.fit_straight(
        p["left"], p["right"], p["speed_mm_s"], p["drift_deg_s"], use, centre, p["quality"]
    )
    return curves


def clean_pivots(p: dict[str, np.ndarray], motion: str) -> np.ndarray:
    """(steps, robots) which pivot points to fit: clean motions at known values."""
    use = mm.clean_pivots(p["rate_deg_s"], p["circle_deg_s"], p["radius_mm"])
    return use & np.isfinite(p[motion])


def clean_straights(p: dict[str, np.ndarray]) -> np.ndarray:
    """(steps, robots) which straight points to fit: clean drives at known values."""
    use = mm.clean_straights(p["speed_mm_s"], p["drift_deg_s"])
    return use & np.isfinite(p["left"]) & np.isfinite(p["right"])


def working_ranges(curves: dict[str, object]) -> Ranges:
    """Each motor's working range (low, high), each (robots, 2) for left and right: the
    values at which it pivoted the robot cleanly, a little widened (NaN: not known)."""
    left, right = curves["left"], curves["right"]
    low = np.stack([left.low, right.low], axis=1) - WORKING_MARGIN
    high = np.stack([left.high, right.high], axis=1) + WORKING_MARGIN
    return low, high


def choose_values(
    record: MotorRecord,
    curves: dict[str, object],
    previous: np.ndarray | None,
    last_round: str,
    reach: float = mm.REACH,
) -> tuple[np.ndarray, Ranges]:
    """Whole values (robots, 4) for the targets, or a step towards one out of reach of what
    was measured so far (a probing pair where no straight plane fits yet); NaN for a robot
    that never moved. A robot within the tolerances in ``last_round`` keeps its values.
    Also the motors' working ranges the straight values were kept within."""
    o = record.options
    out = np.full((record.uids.size, 4), np.nan)
    for motion, column in (("left", 0), ("right", 1)):
        chosen = mm.choose_pivot(curves[motion], o.turn_deg_s, o.limit, reach).values
        p = record.points(motion)
        probe = mm.probe_pivot(p[motion], p["rate_deg_s"], clean_pivots(p, motion), o.turn_deg_s)
        probe = np.where((probe >= 1) & (probe <= o.limit), probe, np.nan)
        out[:, column] = np.where(curves[motion].points >= 2, chosen, probe)
    working = working_ranges(curves)
    choice = mm.choose_straight(
        curves["straight"],
        o.speed_mm_s,
        o.limit,
        o.speed_tolerance,
        o.drift_tolerance_deg_10cm,
        working,
        reach,
    )
    p = record.points("straight")
    probe = mm.probe_straight(
        p["left"], p["right"], p["speed_mm_s"], clean_straights(p), o.speed_mm_s
    )
    probe = np.where((probe >= 1) & (probe <= o.limit), probe, np.nan)
    unfitted = (curves["straight"].points < 3)[:, None] | np.isnan(choice.values)
    out[:, 2:4] = np.where(unfitted, probe, choice.values)
    if previous is not None:
        keep = within_tolerances(record, last_round) | np.isnan(out).any(axis=1)
        out[keep] = previous[keep]
    return out, working


def within_tolerances(record: MotorRecord, prefix: str) -> np.ndarray:
    """(robots,) whether a round's checks were all within the tolerances."""
    o = record.options
    figures = record.check_figures(prefix)
    if figures is None:
        return np.zeros(record.uids.size, bool)
    t, v = o.turn_deg_s, o.speed_mm_s
    with np.errstate(all="ignore"):
        return (
            (np.abs(figures["left_deg_s"] - t) <= o.turn_tolerance * t)
            & (np.abs(figures["right_deg_s"] - t) <= o.turn_tolerance * t)
            & (np.abs(figures["speed_mm_s"] - v) <= o.speed_tolerance * v)
            & (np.abs(figures["drift_deg_10cm"]) <= o.drift_tolerance_deg_10cm)
        )


def judge(
    record: MotorRecord,
    curves: dict[str, object],
    values: np.ndarray,
    measured: dict[str, np.ndarray],
    lab_s: float,
) -> MotorResult:
    """The verified result: every robot's errors against the targets, whether its curves
    reach every target, and the problems found (each also noted in the session)."""
    o = record.options
    uids = record.uids
    with np.errstate(all="ignore"):
        errors = {
            "left_pct": 100 * (measured["left_deg_s"] / o.turn_deg_s - 1),
            "right_pct": 100 * (measured["right_deg_s"] / o.turn_deg_s - 1),
            "speed_pct": 100 * (measured["speed_mm_s"] / o.speed_mm_s - 1),
            "drift_deg_10cm": measured["drift_deg_10cm"],
        }
    problems: list[str] = []
    reachable = np.ones(uids.size, bool)
    for motion in ("left", "right"):
        choice = mm.choose_pivot(curves[motion], o.turn_deg_s, o.limit)
        reachable &= choice.reachable
        problems += _unreachable_pivots(uids, motion, choice.reachable, curves[motion], o)
    straight = mm.choose_straight(
        curves["straight"], o.speed_mm_s, o.limit, o.speed_tolerance, o.drift_tolerance_deg_10cm
    )
    reachable &= straight.reachable
    for uid in uids[~straight.reachable]:
        problems.append(
            f"robot {uid}: no straight pair reaches {o.speed_mm_s:g} mm/s without drift "
            f"within the values measured (limit {o.limit})"
        )
    for uid in uids[np.isnan(measured["speed_mm_s"]) | np.isnan(measured["left_deg_s"])]:
        problems.append(f"robot {uid}: not measured in the verification (left the view?)")
    for problem in problems:
        record.session.note(problem)
    return MotorResult(
        uids=uids,
        values=values,
        measured=measured,
        errors=errors,
        reachable=reachable,
        curves=curves,
        lab_s=lab_s,
        spread_before_pct=spread_before_pct(record),
        problems=tuple(problems),
    )


def _unreachable_pivots(uids, motion: str, reachable, curve, options: MotorOptions) -> list[str]:
    """One line per robot whose pivot curve does not reach the target."""
    target = options.turn_deg_s
    lines = []
    for row in np.flatnonzero(~reachable):
        uid = uids[row]
        if curve.points[row] < 2:
            lines.append(f"robot {uid}: did not pivot {motion} cleanly at any value")
            continue
        ends = curve.intercept[row] + curve.slope[row] * np.array([curve.low[row], curve.high[row]])
        lines.append(
            f"robot {uid}: pivots {motion} at {np.nanmin(ends):.1f}..{np.nanmax(ends):.1f} "
            f"deg/s over the values measured; {target:g} deg/s is out of its reach"
        )
    return lines


def spread_before_pct(record: MotorRecord) -> float:
    """How far apart the robots were at the sweep's middle values: the largest of the three
    motions' (max - min) / median of pivot rate or speed, percent."""
    o = record.options
    spreads = []
    middle_turn = o.sweep_turn[len(o.sweep_turn) // 2]
    middle_pair = o.sweep_straight[(len(o.sweep_straight) - 1) // 2]
    names = (
        (f"sweep-left-{middle_turn}", "rate_deg_s"),
        (f"sweep-right-{middle_turn}", "rate_deg_s"),
        (f"sweep-straight-{middle_pair[0]}-{middle_pair[1]}", "speed_mm_s"),
    )
    for name, key in names:
        figure = record.step(name)[key]
        figure = figure[np.isfinite(figure)]
        if figure.size >= 2 and np.median(figure) > 0:
            spreads.append(100 * np.ptp(figure) / np.median(figure))
    return float(max(spreads)) if spreads else float("nan")

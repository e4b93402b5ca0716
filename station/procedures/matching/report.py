"""A comparison's outputs: ``match.json`` (every number), ``report.md`` with figures, a summary.

``match.json`` keys (stable; ``schema`` changes when they do). Units are in the key names
(``_s`` seconds from RUN, ``_mm``, ``_mm_s``, ``_deg_s``); shares are 0..1, percentiles
0..100; a number that does not exist (never reached, no segment) is null.

- ``schema``: "kilostation.match/2"; ``headline``: "agree" or "disagree";
  ``checks``: [{name, value, threshold, fails, text}] (station.procedures.matching.verdict);
  ``summary``: the text summary.
- ``alignment``: offset_s, step_s, start_s, end_s, samples, robots, uids, ensemble_runs,
  ensemble_run_labels, median_run (the label of the simulated run shown under /sim).
- ``context``: minimum_mm, success_radius_mm, success_state, arena_mm; ``settings``: every
  MatchSettings field.
- ``envelope``: coverage, floor_mm, swarm_share_inside, most_divergent (uids),
  robots: [{uid, share_inside, share_percentile, member_share_median, median_distance_mm,
  rmse_mm, max_distance_mm, median_spread_mm, distance_to_spread}],
  member_shares (runs x robots), series: {t_s, robots_inside, median_distance_mm,
  median_spread_mm} (the swarm's median over robots).
- ``motion``: robots: [{uid, sim_segments, moved_mm and sim_moved_mm (farthest from the
  first known position: the real robot, its copies' median), sim_least_moved_mm (the least
  of its copies in every simulated run), and for each of ``straight``
  (mm/s), ``left`` and ``right`` (pivots, deg/s): <kind>_rate, <kind>_segments,
  <kind>_assumed, <kind>_error, <kind>_sim_rate}], median_error: {straight, left, right}.
- ``successes``: radius_mm, still_s, still_mm, real: {count, first_s, half_s,
  robot_times_s: {uid: s or null}}, ensemble: {count, first_s, half_s} (lists, one per run),
  percentiles: {count, first_s, half_s}, curve_test: {distance (the real success curve's
  mean absolute difference to the simulated ones, robots), baseline (each simulated curve's
  to the other curves of the pool), baseline_median, p_value}.
- ``swarm_test``: final_positions_p, successes_p (the two rank tests' p-values) and p_value
  (the two joined: each run's least p-value ranked among the pool's; the swarm's checks
  fail on it).
- ``convergence``: share_best_in_band, share_mean_in_band, best_rmse, mean_rmse,
  series: {t_s, real_best, real_mean, sim_best_mean, sim_best_p10, sim_best_p90,
  sim_mean_mean, sim_mean_p10, sim_mean_p90}.
- ``final_positions``: uids, real_mm ([x, y] per uid), wasserstein_mm (the real run's mean
  W1 to the simulated runs), baseline_mm (each simulated run's), baseline_median_mm, p_value.
- ``states``: null unless the real run carries ``program_state`` (its LEDs read through the
  program's led_states); else {names, real_known_share (the share of the real robot-samples
  whose state was read), states: [{name, real_share, ensemble_share_p2_5,
  ensemble_share_p97_5, share_outside, real_first_s, ensemble_first_p2_5_s,
  ensemble_first_p97_5_s, ensemble_reached_share, first_outside}]} (matching/states.py: the
  share of time in each state and the time the swarm first reached it, real against the
  ensemble's 2.5 and 97.5 percentiles; a first time never reached is null; a state neither
  side reached is inside; not a check of the headline).
- ``files``: the names of the other outputs, relative to match.json.
- ``trial``: what the caller says about the trial that was matched (``trial match``: the
  program, the ensemble's runs, start and motion model, where the runs are kept); {} if none.
Series hold at most ``settings.series_points`` evenly strided grid samples.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from station.procedures.matching.align import thinned
from station.procedures.matching.compare import MatchResult
from station.procedures.matching.figures import write_figures
from station.procedures.matching.motion import RobotMotion
from station.procedures.matching.recording import write_recording
from station.procedures.matching.states import StateResult

SCHEMA = "kilostation.match/2"
MOTION_KINDS = ("straight", "left", "right")


@dataclass(frozen=True)
class MatchFiles:
    """Where ``write_outputs`` put each output."""

    json: Path
    report: Path
    figures: dict[str, Path]
    recording: Path | None


def plain(value):
    """A JSON-ready copy: numpy to Python, NaN and inf to None, tuples to lists."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, np.generic):
        return plain(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _records(uid: np.ndarray, **columns: np.ndarray) -> list[dict]:
    """Per-robot rows from per-robot arrays."""
    names = list(columns)
    table = zip(uid.tolist(), *(np.asarray(columns[n]).tolist() for n in names), strict=True)
    return [{"uid": row[0], **dict(zip(names, row[1:], strict=True))} for row in table]


def result_dict(
    result: MatchResult, files: dict[str, str] | None = None, trial: Mapping[str, Any] | None = None
) -> dict:
    """Every number of a comparison under the documented keys (module docstring)."""
    a, env, mot, sw = result.aligned, result.envelope, result.motion, result.swarm
    rows = thinned(len(a.t_s), result.settings.series_points)
    series, robots = env.series, env.robots
    valid = series.valid
    conv, succ, final = sw.convergence, sw.successes, sw.final
    data = {
        "schema": SCHEMA,
        "headline": result.headline,
        "checks": [asdict(c) for c in result.verdict.checks],
        "summary": summary_text(result),
        "alignment": {
            "offset_s": a.offset_s,
            "step_s": a.step_s,
            "start_s": a.t_s[0],
            "end_s": a.t_s[-1],
            "samples": len(a.t_s),
            "robots": len(a.uid),
            "uids": a.uid,
            "ensemble_runs": len(a.sim_runs),
            "ensemble_run_labels": a.sim_runs,
            "median_run": a.sim_runs[env.median_run],
        },
        "context": {
            "minimum_mm": result.context.minimum_mm,
            "success_radius_mm": result.context.success_radius_mm,
            "success_state": result.context.success_state,
            "arena_mm": result.context.arena_mm,
        },
        "settings": result.settings.model_dump(),
        "envelope": {
            "coverage": env.coverage,
            "floor_mm": env.floor_mm,
            "swarm_share_inside": env.swarm_share_inside,
            "most_divergent": env.most_divergent,
            "robots": _records(
                robots.uid,
                share_inside=robots.share_inside,
                share_percentile=robots.share_percentile,
                member_share_median=robots.member_share_median,
                median_distance_mm=robots.median_distance_mm,
                rmse_mm=robots.rmse_mm,
                max_distance_mm=robots.max_distance_mm,
                median_spread_mm=robots.median_spread_mm,
                distance_to_spread=robots.distance_to_spread,
            ),
            "member_shares": env.member_shares,
            "series": {
                "t_s": a.t_s[rows],
                "robots_inside": env.robots_inside[rows],
                "median_distance_mm": _row_median(series.distance_mm, valid)[rows],
                "median_spread_mm": _row_median(series.spread_mm, valid)[rows],
            },
        },
        "motion": {
            "robots": _records(
                mot.uid,
                sim_segments=mot.sim_segments,
                moved_mm=mot.moved_mm,
                sim_moved_mm=mot.sim_moved_mm,
                sim_least_moved_mm=mot.sim_least_moved_mm,
                **_motion_columns(mot),
            ),
            "median_error": {name: _nanmedian(getattr(mot, name).error) for name in MOTION_KINDS},
        },
        "successes": {
            "radius_mm": result.context.success_radius_mm,
            "still_s": result.settings.still_s,
            "still_mm": result.settings.still_mm,
            "real": {
                "count": succ.real.count[0],
                "first_s": succ.real.first_s[0],
                "half_s": succ.real.half_s[0],
                "robot_times_s": dict(zip(a.uid.tolist(), succ.real_times_s.tolist(), strict=True)),
            },
            "ensemble": {
                "count": succ.sim.count,
                "first_s": succ.sim.first_s,
                "half_s": succ.sim.half_s,
            },
            "percentiles": {
                "count": succ.percentile_count,
                "first_s": succ.percentile_first,
                "half_s": succ.percentile_half,
            },
            "curve_test": {
                "distance": succ.test.real,
                "baseline": succ.test.baseline,
                "baseline_median": _nanmedian(succ.test.baseline),
                "p_value": succ.test.p_value,
            },
        },
        "swarm_test": {
            "final_positions_p": sw.test.final_p,
            "successes_p": sw.test.successes_p,
            "p_value": sw.test.p_value,
        },
        "convergence": {
            "share_best_in_band": conv.share_best_in_band,
            "share_mean_in_band": conv.share_mean_in_band,
            "best_rmse": conv.best_rmse,
            "mean_rmse": conv.mean_rmse,
            "series": {
                "t_s": a.t_s[rows],
                "real_best": conv.real_best[rows],
                "real_mean": conv.real_mean[rows],
                "sim_best_mean": conv.best_band[0][rows],
                "sim_best_p10": conv.best_band[1][rows],
                "sim_best_p90": conv.best_band[2][rows],
                "sim_mean_mean": conv.mean_band[0][rows],
                "sim_mean_p10": conv.mean_band[1][rows],
                "sim_mean_p90": conv.mean_band[2][rows],
            },
        },
        "final_positions": {
            "uids": final.uid,
            "real_mm": final.real_mm,
            "wasserstein_mm": final.test.real_mm,
            "baseline_mm": final.test.baseline_mm,
            "baseline_median_mm": _nanmedian(final.test.baseline_mm),
            "p_value": final.test.p_value,
        },
        "states": _states_dict(result.states),
        "files": files or {},
        "trial": dict(trial or {}),
    }
    return plain(data)


def _states_dict(states: StateResult | None) -> dict | None:
    """match.json's ``states`` (module docstring), None without the program's states."""
    if states is None:
        return None
    rows = []
    for k, name in enumerate(states.names):
        rows.append(
            {
                "name": name,
                "real_share": states.real_share[k],
                "ensemble_share_p2_5": states.share_band[k, 0],
                "ensemble_share_p97_5": states.share_band[k, 1],
                "share_outside": bool(states.share_outside[k]),
                "real_first_s": states.real_first_s[k],
                "ensemble_first_p2_5_s": states.first_band[k, 0],
                "ensemble_first_p97_5_s": states.first_band[k, 1],
                "ensemble_reached_share": float(np.isfinite(states.sim_first_s[:, k]).mean()),
                "first_outside": bool(states.first_outside[k]),
            }
        )
    return {"names": states.names, "real_known_share": states.real_known_share, "states": rows}


def _states_table(states: StateResult | None) -> list[str]:
    """report.md's section on the program's states (none without them)."""
    if states is None:
        return []
    lines = [
        "## Program states (LEDs read by the camera)",
        "",
        f"The camera read a state for {_pct(states.real_known_share)} of the robot-samples. "
        "Share of time in each state and the time the swarm first reached it, real against the ensemble's 2.5-97.5% range; not part of the headline.",
        "",
        "| state | share real | share ensemble | first reached real (s) "
        "| first reached ensemble (s) | |",
        "|---|---:|---:|---:|---:|---|",
    ]
    for k, name in enumerate(states.names):
        share, first = states.share_band[k], states.first_band[k]
        flags = [
            w
            for w, bad in (("share", states.share_outside[k]), ("first", states.first_outside[k]))
            if bad
        ]
        lines.append(
            f"| {name} | {_pct(states.real_share[k])} | {_pct(share[0])}-{_pct(share[1])} "
            f"| {_never(states.real_first_s[k])} | {_never(first[0])}-{_never(first[1])} "
            f"| {'outside: ' + ', '.join(flags) if flags else 'inside'} |"
        )
    return [*lines, ""]


def _never(value: float) -> str:
    return "never" if np.isinf(value) else _num(value)


def _motion_columns(motion: RobotMotion) -> dict[str, np.ndarray]:
    """Per-robot motion columns named <kind>_<figure>."""
    return {
        f"{kind}_{field}": getattr(getattr(motion, kind), field)
        for kind in MOTION_KINDS
        for field in ("rate", "segments", "assumed", "error", "sim_rate")
    }


def _nanmedian(values: np.ndarray) -> float:
    values = np.asarray(values, dtype=float)
    values = values[~np.isnan(values)]
    return float(np.median(values)) if values.size else float("nan")


def _row_median(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """The median over robots at each time where known, (samples,)."""
    from station.procedures.matching.stats import nan_median

    return nan_median(np.where(valid, values, np.nan).T)


def summary_text(result: MatchResult) -> str:
    """A few lines: the headline, why, and the robots that left their envelope most."""
    verdict, env = result.verdict, result.envelope
    lines = [f"matched trial: {verdict.headline.upper()}"]
    failing = verdict.failing
    lines.append("why:" if failing else "checks (all pass):")
    lines += [f"  - {c.text}" for c in (failing or verdict.checks)]
    share = dict(zip(env.robots.uid.tolist(), env.robots.share_inside.tolist(), strict=True))
    named = ", ".join(f"uid {u} ({100 * share[u]:.0f}% inside)" for u in env.most_divergent)
    lines.append(f"most divergent robots: {named}")
    return "\n".join(lines)


def _robot_table(result: MatchResult) -> list[str]:
    """The per-robot Markdown table: envelope, then each motion as measured (segments) / model."""
    env, mot = result.envelope.robots, result.motion
    lines = [
        "| uid | inside | sim copies inside | median distance (mm) | median spread (mm) "
        "| speed (mm/s) | left pivot (deg/s) | right pivot (deg/s) |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for k, uid in enumerate(env.uid):  # one table row per robot
        motions = " | ".join(
            f"{_num(m.rate[k])} ({int(m.segments[k])}) / {_num(m.assumed[k])}"
            for m in (mot.straight, mot.left, mot.right)
        )
        lines.append(
            f"| {int(uid)} | {_pct(env.share_inside[k])} | {_pct(env.member_share_median[k])} "
            f"| {_num(env.median_distance_mm[k])} | {_num(env.median_spread_mm[k])} | {motions} |"
        )
    return lines


def _pct(value: float) -> str:
    return "n/a" if not np.isfinite(value) else f"{100 * value:.0f}%"


def _num(value: float, digits: int = 1) -> str:
    return "n/a" if not np.isfinite(value) else f"{value:.{digits}f}"


def report_markdown(
    result: MatchResult, figures: dict[str, str], trial: Mapping[str, Any] | None = None
) -> str:
    """report.md: the summary, the checks, the swarm's figures and the per-robot table."""
    a, sw = result.aligned, result.swarm
    succ = sw.successes
    checks = [
        f"| {c.name} | {_num(c.value, 3)} | {c.threshold} | {'FAILS' if c.fails else 'ok'} |"
        for c in result.verdict.checks
    ]
    lines = [
        "# Matched trial: real against simulated",
        "",
        "```",
        summary_text(result),
        "```",
        "",
        f"{len(a.uid)} robots, {len(a.sim_runs)} simulated runs, compared on one clock from "
        f"{a.t_s[0]:.1f} to {a.t_s[-1]:.1f} s after RUN every {a.step_s:.3f} s "
        f"(real run shifted by {a.offset_s:g} s).",
        "",
        "## Checks",
        "",
        "| check | value | passes when | result |",
        "|---|---:|---|---|",
        *checks,
        "",
        "## Swarm",
        "",
        f"- Successes (within {result.context.success_radius_mm:g} mm of the minimum, still for "
        f"{result.settings.still_s:g} s, or declared): real {int(succ.real.count[0])}, "
        f"ensemble median {np.median(succ.sim.count):g} "
        f"(percentile {_num(succ.percentile_count, 0)}); time to first success "
        f"{_num(succ.real.first_s[0])} s (percentile {_num(succ.percentile_first, 0)}), "
        f"to half {_num(succ.real.half_s[0])} s (percentile {_num(succ.percentile_half, 0)}); "
        f"success-curve rank test p-value {succ.test.p_value:.3f}.",
        f"- Convergence: the real swarm's best value stayed inside the ensemble's 10-90% band "
        f"{_pct(sw.convergence.share_best_in_band)} of the time, its mean "
        f"{_pct(sw.convergence.share_mean_in_band)}.",
        f"- Final positions: Wasserstein {sw.final.test.real_mm:.1f} mm to the simulated runs "
        f"against {np.median(sw.final.test.baseline_mm):.1f} mm between them; "
        f"p-value {sw.final.test.p_value:.3f}.",
        f"- The two rank tests joined (the least p-value of each run, ranked among the "
        f"runs'): p-value {sw.test.p_value:.3f}.",
        "",
    ]
    titles = {
        "trajectories": "Trajectories",
        "convergence": "Convergence",
        "envelope": "Envelope shares",
        "motion": "Speed and pivot rates against the model",
        "final_positions": "Final positions",
    }
    for name, file in figures.items():
        lines += [f"## {titles.get(name, name)}", "", f"![{name}]({file})", ""]
    lines += _states_table(result.states)
    lines += ["## Robots", "", *_robot_table(result), ""]
    if trial:
        lines += ["## Trial", "", *(f"- {key}: {value}" for key, value in trial.items()), ""]
    return "\n".join(lines)


def write_outputs(
    result: MatchResult,
    out_dir: str | Path,
    *,
    recording: bool = True,
    recording_id: str = "match",
    trial: Mapping[str, Any] | None = None,
) -> MatchFiles:
    """Write match.json, report.md, figures/*.png and (unless told not to) match.rrd;
    ``trial`` (plain values) goes into match.json and report.md as said of the trial."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figures = write_figures(result, out / "figures")
    relative = {name: path.relative_to(out).as_posix() for name, path in figures.items()}
    rrd = write_recording(result, out / "match.rrd", recording_id) if recording else None
    files = {"report": "report.md", "figures": relative}
    if rrd is not None:
        files["recording"] = rrd.name
    json_path = out / "match.json"
    json_path.write_text(json.dumps(result_dict(result, files, trial), indent=1, allow_nan=False))
    report = out / "report.md"
    report.write_text(report_markdown(result, relative, trial))
    return MatchFiles(json=json_path, report=report, figures=figures, recording=rrd)

"""What ``trial fit`` writes: ``FIT/fit.json`` (every parameter: estimate, 90% credible
interval, prior, how it was fitted; the headlines), ``FIT/report.md`` with
``FIT/figures/posterior.png`` (each parameter's posterior), and ``FIT/trial.toml`` (the fitted
spec, ``spec_file``)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from station.procedures.fitting.abc import ACCEPT, GENERATIONS, MIN_PARTICLES
from station.procedures.fitting.fit import FitResult
from station.procedures.fitting.summaries import NAMES
from station.procedures.fitting.tracks import BOOTSTRAP, KEYS

FIT_FILE = "fit.json"
REPORT_FILE = "report.md"
SPEC_FILE = "trial.toml"
MATCH_DIR = "match"
FIGURE = "figures/posterior.png"
ABC_METHOD = (
    "sequential ABC (population Monte Carlo, {generations} generations of {batch} simulated "
    "runs, each keeping its {share:.0%} nearest, within the previous generation's tolerance "
    "where at least {least} are) on the batched ensemble, over per-robot summary statistics "
    "({names})"
)
TRACK_METHOD = (
    "measured from the real run's tracks: the median of {n} segment(s); interval: bootstrap "
    "over its segments ({draws} draws)"
)


@dataclass(frozen=True)
class Headlines:
    """The match's headline with the preset, with the lab's profiles (None: no --profiles)
    and with the fitted simulator."""

    preset: str
    calibrated: str | None
    fitted: str


def _r(value: float) -> float | None:
    return round(float(value), 4) if np.isfinite(value) else None


def parameters_json(fit: FitResult) -> list[dict]:
    """Every ABC parameter: estimate, 90% interval, prior, method."""
    abc = fit.abc
    batch = abc.simulated // len(abc.tolerances)
    method = ABC_METHOD.format(
        generations=len(abc.tolerances),
        batch=batch,
        share=ACCEPT,
        least=MIN_PARTICLES,
        names=", ".join(NAMES),
    )
    out = []
    for parameter in abc.parameters:
        e = fit.estimates[parameter.key]
        out.append(
            {
                "name": parameter.key,
                "what": parameter.what,
                "sim_key": f"sim.{parameter.key}",
                "estimate": _r(e.estimate),
                "interval_90": [_r(e.low), _r(e.high)],
                "prior": {"kind": "uniform", "low": parameter.low, "high": parameter.high},
                "fitted_by": method,
            }
        )
    return out


def motion_json(fit: FitResult) -> list[dict]:
    """Each robot without a profile: its measured speed and pivot rates with intervals."""
    motion, out = fit.motion, []
    rows = {uid: row for row, uid in enumerate(motion.uid.tolist())}
    for uid in fit.motion_uids:
        row = rows[uid]
        entry = {"uid": uid}
        for k, key in enumerate(KEYS):
            n = int(motion.segments[row, k])
            entry[key] = {
                "estimate": _r(motion.rate[row, k]),
                "interval_90": [_r(motion.low[row, k]), _r(motion.high[row, k])],
                "prior": None,
                "fitted_by": TRACK_METHOD.format(n=n, draws=BOOTSTRAP) if n else "no segment",
            }
        out.append(entry)
    return out


def fit_json(fit: FitResult, headlines: Headlines, budget: int, real_run: str) -> dict:
    """The content of fit.json."""
    return {
        "real_run": real_run,
        "seed": fit.seed,
        "budget": budget,
        "simulated_runs": fit.abc.simulated,
        "generations": len(fit.abc.tolerances),
        "tolerances": [_r(t) for t in fit.abc.tolerances],
        "particles": list(fit.abc.kept),
        "parameters": parameters_json(fit),
        "robot_motion": motion_json(fit),
        "profiles": fit.fitted_spec.sim.profiles,
        "headlines": {
            "preset": headlines.preset,
            "calibrated": headlines.calibrated,
            "fitted": headlines.fitted,
        },
        "spec": SPEC_FILE,
        "match": f"{MATCH_DIR}/match.json",
        "figure": FIGURE,
    }


def posterior_figure(fit: FitResult, path: Path) -> Path:
    """Each parameter's posterior: weighted histogram of the last particles, the prior's range,
    the estimate and the 90% interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    abc = fit.abc
    figure, axes = plt.subplots(1, len(abc.parameters), figsize=(4 * len(abc.parameters), 3.2))
    for k, (ax, parameter) in enumerate(zip(np.atleast_1d(axes), abc.parameters, strict=True)):
        e = fit.estimates[parameter.key]
        edges = np.linspace(parameter.low, parameter.high, 21)
        ax.hist(abc.particles[:, k], bins=edges, weights=abc.weights, density=True, color="C0")
        ax.axhline(1 / (parameter.high - parameter.low), color="grey", ls=":", label="prior")
        ax.axvspan(e.low, e.high, color="C1", alpha=0.2, label="90% interval")
        ax.axvline(e.estimate, color="C1", label="estimate")
        ax.set_title(parameter.what, fontsize=9)
        ax.set_xlim(parameter.low, parameter.high)
    np.atleast_1d(axes)[0].legend(fontsize=7)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def report_text(data: dict) -> str:
    """report.md: the headlines, each parameter, the robots' motion, the figure."""
    heads = data["headlines"]
    lines = [
        "# Fitted simulator",
        "",
        f"- preset: **{heads['preset']}**",
        f"- calibrated: **{heads['calibrated'] or 'no profiles given'}**",
        f"- fitted: **{heads['fitted']}**",
        "",
        f"{data['simulated_runs']} simulated runs in {data['generations']} generations "
        f"(tolerances {data['tolerances']}), seed {data['seed']}.",
        "",
        "| parameter | estimate | 90% interval | prior |",
        "|---|---|---|---|",
    ]
    for p in data["parameters"]:
        low, high = p["interval_90"]
        prior = p["prior"]
        lines.append(
            f"| {p['name']} | {p['estimate']} | {low} .. {high} | "
            f"uniform {prior['low']} .. {prior['high']} |"
        )
    if data["robot_motion"]:
        lines += ["", "| uid | " + " | ".join(KEYS) + " |", "|---|" + "---|" * len(KEYS)]
        for robot in data["robot_motion"]:
            cells = []
            for key in KEYS:
                figure = robot[key]
                low, high = figure["interval_90"]
                cells.append(
                    "-" if figure["estimate"] is None else f"{figure['estimate']} ({low} .. {high})"
                )
            lines.append(f"| {robot['uid']} | " + " | ".join(cells) + " |")
    lines += [
        "",
        f"![posterior]({FIGURE})",
        "",
        f"The fitted match: [{data['match']}]({data['match']}).",
    ]
    return "\n".join(lines) + "\n"


def write_fit(out: Path, fit: FitResult, headlines: Headlines, budget: int, real_run: str) -> Path:
    """fit.json, report.md and the figure into ``out``; the path of fit.json."""
    data = fit_json(fit, headlines, budget, real_run)
    posterior_figure(fit, out / FIGURE)
    (out / REPORT_FILE).write_text(report_text(data))
    path = out / FIT_FILE
    path.write_text(json.dumps(data, indent=1) + "\n")
    return path


__all__ = ["GENERATIONS", "Headlines", "write_fit"]

"""The study's tables: one row per run, and one summary row per function x algorithm x noise."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import pandas as pd

from sim_backend.pso.config import StudyConfig
from sim_backend.pso.metrics import REGION_NAMES, RunMetrics, summarise
from sim_backend.pso.study import ChunkResult, problem_for, scenarios

SUMMARY_COLUMNS = [
    "function",
    "algorithm",
    "noise",
    "runs",
    "acc_max",
    "acc_mean",
    "acc_min",
    "consistency",
    "acc_std",
    "success_radius",
    "success_diameter",
    "basin",
    "first_ring",
    "second_ring",
]


def runs_table(config: StudyConfig, chunks: Iterable[ChunkResult]) -> pd.DataFrame:
    """One row per run: scenario, final best, accuracy, distance, region and progression, in
    study order whatever order the chunks finished in."""
    order = {scenario: k for k, scenario in enumerate(scenarios(config))}
    frames = []
    for chunk in sorted(chunks, key=lambda c: (order[c.scenario], c.chunk)):
        count = len(chunk.final_best)
        frame = pd.DataFrame(
            {
                "function": chunk.scenario.function,
                "algorithm": chunk.scenario.algorithm,
                "noise": chunk.scenario.noise,
                "run": np.arange(chunk.first_run, chunk.first_run + count),
                "setting": config.setting,
                "memory": config.memory,
            }
        )
        for axis, name in enumerate(_axis_names(chunk.final_best.shape[1])):
            frame[f"best_{name}"] = chunk.final_best[:, axis]
        frame["accuracy"] = chunk.metrics.accuracy
        frame["distance"] = chunk.metrics.distance
        region = chunk.metrics.region
        frame["region"] = (
            pd.Series([REGION_NAMES[k] for k in region]) if region is not None else None
        )
        frame["progression"] = list(chunk.progression)
        frames.append(frame)
    if not frames:
        return pd.DataFrame(columns=["function", "algorithm", "noise", "run"])
    return pd.concat(frames, ignore_index=True)


def summary_table(config: StudyConfig, runs: pd.DataFrame) -> pd.DataFrame:
    """One row per function x algorithm x noise, in the spec's columns (ring shares: Rastrigin)."""
    rows = []
    for (function, algorithm, noise), group in runs.groupby(
        ["function", "algorithm", "noise"], sort=False
    ):
        problem = problem_for(config, function)
        region = group["region"].to_numpy()
        metrics = RunMetrics(
            accuracy=group["accuracy"].to_numpy(),
            distance=group["distance"].to_numpy(),
            region=(
                np.array([REGION_NAMES.index(r) for r in region])
                if function == "rastrigin"
                else None
            ),
        )
        summary = summarise(problem, metrics)
        shares = summary.region_shares or {}
        rows.append(
            {
                "function": function,
                "algorithm": algorithm,
                "noise": noise,
                "runs": len(group),
                "acc_max": summary.acc_max,
                "acc_mean": summary.acc_mean,
                "acc_min": summary.acc_min,
                "consistency": summary.consistency,
                "acc_std": summary.acc_std,
                "success_radius": summary.success_radius,
                "success_diameter": summary.success_diameter,
                "basin": shares.get("basin", np.nan),
                "first_ring": shares.get("first_ring", np.nan),
                "second_ring": shares.get("second_ring", np.nan),
            }
        )
    return pd.DataFrame(rows, columns=SUMMARY_COLUMNS)


def summary_markdown(config: StudyConfig, summary: pd.DataFrame) -> str:
    """The summary as a Markdown table, with the study's settings above it."""
    radius_unit = "mm" if config.setting == "arena" else "units"
    lines = [
        "# Particle study: PSO vs neighbourhood PSO under noise",
        "",
        f"Setting: {config.setting}; {config.particles} particles, {config.iterations} iterations, "
        f"{config.runs} runs per scenario; seed {config.seed}; memory: {config.memory}; "
        f"inertia: {config.schedule}.",
        _finished_line(config, int(summary["runs"].sum())),
        "Accuracy is |f(final best)| on the true function; consistency is "
        "sqrt(sum over runs of (accuracy - mean)^2), with the standard deviation beside it; "
        f"success is the share of runs ending within the radius / diameter tolerance ({radius_unit}). "
        "Ring columns (Rastrigin): share of runs ending in the optimum's basin, the first and "
        "the second ring of local minima.",
        "",
    ]
    header = SUMMARY_COLUMNS
    lines.append("| " + " | ".join(header) + " |")
    lines.append("|" + "---|" * len(header))
    for row in summary.itertuples(index=False):
        cells = []
        for name, value in zip(header, row, strict=True):
            cells.append(_cell(name, value))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _finished_line(config: StudyConfig, finished: int) -> str:
    """How many of the study's runs finished, and that it was interrupted if not all did."""
    total = len(scenarios(config)) * config.runs
    if finished >= total:
        return f"Runs finished: all {total}."
    return (
        f"**Interrupted**: {finished} of {total} runs finished; the table counts only those "
        "(see its runs column)."
    )


def _cell(name: str, value: object) -> str:
    """A Markdown table cell: shares as percentages, figures to four significant digits."""
    if isinstance(value, str):
        return value
    if name == "runs":
        return str(int(value))  # type: ignore[call-overload]
    if isinstance(value, float) and np.isnan(value):
        return ""
    if name in ("success_radius", "success_diameter", "basin", "first_ring", "second_ring"):
        return f"{100 * float(value):.0f}%"  # type: ignore[arg-type]
    if name == "noise":
        return f"{float(value):g}"  # type: ignore[arg-type]
    return f"{float(value):.4g}"  # type: ignore[arg-type]


def _axis_names(dims: int) -> list[str]:
    """Column suffixes for the final best's coordinates: x, y, then x3, x4, ..."""
    names = ["x", "y"][:dims]
    return names + [f"x{k}" for k in range(3, dims + 1)]

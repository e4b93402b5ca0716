"""The study's summary table: one row per algorithm x condition."""

from __future__ import annotations

import numpy as np
import pandas as pd

from sim_backend.study.config import NEAR_MIN_MM

SUMMARY_COLUMNS = [
    "algorithm",
    "distance_noise",
    "msg_success",
    "robots",
    "runs",
    "successes",
    "success_pct",
    "successes_near_min",
    "t_first_success_s",
    "t_half_success_s",
]
KEYS = ["algorithm", "distance_noise", "msg_success"]


def _run_times(group: pd.DataFrame) -> pd.DataFrame:
    """Per run: time of the first success and of half the swarm succeeding (NaN if never)."""
    robots = group.groupby("run")["uid"].count().iloc[0]
    half = int(np.ceil(robots / 2))

    def times(run: pd.DataFrame) -> pd.Series:
        t = np.sort(run["success_t_s"].dropna().to_numpy())
        return pd.Series(
            {"first": t[0] if t.size else np.nan, "half": t[half - 1] if t.size >= half else np.nan}
        )

    return group.groupby("run")[["success_t_s"]].apply(times)


def summarise(runs: pd.DataFrame) -> pd.DataFrame:
    """Successes (and those within 66 mm of the global minimum) and mean times to success.

    ``t_first_success_s`` and ``t_half_success_s`` are means over the runs in which the event
    happened (NaN when it never did).
    """
    rows = []
    for key, group in runs.groupby(KEYS, sort=False):
        robots = int(group.groupby("run")["uid"].count().iloc[0])
        n_runs = int(group["run"].nunique())
        success = group["success"].to_numpy(bool)
        near = success & (group["global_min_mm"].to_numpy() <= NEAR_MIN_MM)
        times = _run_times(group)
        rows.append(
            dict(
                zip(KEYS, key, strict=True),
                robots=robots,
                runs=n_runs,
                successes=int(success.sum()),
                success_pct=100.0 * success.sum() / (robots * n_runs),
                successes_near_min=int(near.sum()),
                t_first_success_s=float(times["first"].mean()),
                t_half_success_s=float(times["half"].mean()),
            )
        )
    return pd.DataFrame(rows, columns=SUMMARY_COLUMNS)


def markdown_table(summary: pd.DataFrame) -> str:
    """The summary as a Markdown table (numbers rounded for reading)."""
    header = "| " + " | ".join(summary.columns) + " |"
    rule = "|" + "|".join("---" for _ in summary.columns) + "|"
    lines = [header, rule]
    for row in summary.itertuples(index=False):
        cells = []
        for value in row:
            if isinstance(value, float):
                cells.append("" if np.isnan(value) else f"{value:.1f}")
            else:
                cells.append(str(value))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def minima_counts(runs: pd.DataFrame) -> pd.DataFrame:
    """Per algorithm and minimum: robots that succeeded within 66 mm of it, farther, not at all."""
    frame = runs.assign(
        near=runs["success"] & runs["near_nearest_min"],
        far=runs["success"] & ~runs["near_nearest_min"],
        none=~runs["success"],
    )
    return (
        frame.groupby(["algorithm", "nearest_min"], sort=False)[["near", "far", "none"]]
        .sum()
        .reset_index()
    )

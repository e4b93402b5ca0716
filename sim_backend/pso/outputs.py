"""Writing a particle study's outputs into one folder: runs, summary, figures."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from sim_backend.pso.config import StudyConfig
from sim_backend.pso.figures import quad_chart
from sim_backend.pso.functions import FUNCTION_NAMES
from sim_backend.pso.tables import summary_markdown, summary_table


@dataclass(frozen=True)
class StudyOutputs:
    """Where a study's files went."""

    runs: Path
    summary_csv: Path
    summary_md: Path
    figures: list[Path]


def write_study(config: StudyConfig, runs: pd.DataFrame, out_dir: Path) -> StudyOutputs:
    """Write the runs table (``runs_table``), summary.csv, summary.md and figures/<function>.png
    under ``out_dir``, replacing an earlier study's; summary.md says how many runs finished."""
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = summary_table(config, runs)
    runs_path = out_dir / "runs.parquet"
    runs.to_parquet(runs_path, index=False)
    csv_path = out_dir / "summary.csv"
    summary.to_csv(csv_path, index=False)
    md_path = out_dir / "summary.md"
    md_path.write_text(summary_markdown(config, summary))
    (out_dir / "config.json").write_text(config.model_dump_json(indent=2) + "\n")
    unit = "mm" if config.setting == "arena" else "units"
    figures = [
        quad_chart(runs, function, unit, out_dir / "figures" / f"{function}.png")
        for function in pd.unique(runs["function"])
    ]
    remove_stale_figures(out_dir / "figures", figures)
    return StudyOutputs(runs=runs_path, summary_csv=csv_path, summary_md=md_path, figures=figures)


def remove_study(out_dir: Path) -> None:
    """Delete the results a run wrote under ``out_dir`` (runs, summaries, charts), for a study
    stopped at once: none then describes fewer runs than its parts hold (config.json stays)."""
    for name in ("runs.parquet", "summary.csv", "summary.md"):
        (out_dir / name).unlink(missing_ok=True)
    remove_stale_figures(out_dir / "figures", [])


def remove_stale_figures(folder: Path, written: list[Path]) -> None:
    """Delete the function charts an earlier study left in ``folder`` and this one did not
    draw (a function it did not run, or whose runs did not finish), so all are current."""
    for function in FUNCTION_NAMES:
        path = folder / f"{function}.png"
        if path not in written:
            path.unlink(missing_ok=True)

"""Writing a sweep's outputs: the table (Parquet and CSV), figures, a Markdown summary."""

from __future__ import annotations

from pathlib import Path

from sim_backend.study.summary import markdown_table
from sim_backend.sweep.figures import parameter_figure
from sim_backend.sweep.runner import SweepResult
from sim_backend.sweep.spec import Sweep

VARYING = ("algorithm", "distance_noise", "msg_success")  # columns a point may hold several of


def figure_columns(result: SweepResult, sweep: Sweep) -> list[str]:
    """The table's columns for the swept parameters, then the other varying ones."""
    table = result.table
    columns = [name for name in sweep.swept if name in table.columns]
    for name in VARYING:
        if name in table.columns and name not in columns and table[name].nunique() > 1:
            columns.append(name)
    return columns


def write_sweep(result: SweepResult, sweep: Sweep, out: Path, source: str) -> list[Path]:
    """sweep.parquet, sweep.csv, sweep.md and figures/<parameter>.png under ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    table = result.table
    parquet, csv, md = out / "sweep.parquet", out / "sweep.csv", out / "sweep.md"
    table.to_parquet(parquet, index=False)
    table.to_csv(csv, index=False)
    varying = figure_columns(result, sweep)
    figures = [
        parameter_figure(
            table, name, [o for o in varying if o != name], out / "figures" / f"{name}.png"
        )
        for name in sweep.swept
        if name in table.columns and len(table)
    ]
    state = (
        f"All {result.points_total} points finished."
        if result.complete
        else f"**Interrupted**: {result.points_complete} of {result.points_total} points "
        "finished; the table counts the runs that did (see its runs and complete columns)."
    )
    md.write_text(
        f"# Sweep: {source}\n\n"
        f"Swept: {', '.join(sweep.swept)}; {result.points_total} points. {state}\n\n"
        "One row per point, algorithm and condition. success_pct and near_min_pct are shares of "
        "robots x runs (near: within 66 mm of the global minimum); times are means over the runs "
        "in which the event happened. Figures: figures/<parameter>.png.\n\n"
        + (markdown_table(table) if len(table) else "No point finished a run.\n")
    )
    return [parquet, csv, md, *figures]

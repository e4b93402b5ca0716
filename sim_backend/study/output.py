"""Writing the study's results: Parquet, summary CSV and Markdown, figures, the configuration."""

from __future__ import annotations

from pathlib import Path

from sim_backend.study.config import FIELD_DURATION_S, StudyConfig
from sim_backend.study.figures import convergence_figure, minima_figure
from sim_backend.study.runner import StudyResult
from sim_backend.study.summary import markdown_table, summarise
from sim_backend.world.light import TIMED_KINDS


def write_outputs(result: StudyResult, config: StudyConfig, out: Path) -> list[Path]:
    """Every output file of the study under ``out``; returns the paths written."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    runs_path = out / "runs.parquet"
    result.runs.to_parquet(runs_path, index=False)
    samples_path = out / "samples.parquet"
    result.samples.to_parquet(samples_path, index=False)
    summary = summarise(result.runs)
    csv_path = out / "summary.csv"
    summary.to_csv(csv_path, index=False)
    md_path = out / "summary.md"
    title = f"# Swarm study: {config.field} field, {config.duration:g} s\n\n"
    note = (
        f"Runs finished: all {result.runs_total}.\n\n"
        if result.complete
        else f"**Interrupted**: {result.runs_finished} of {result.runs_total} runs finished; "
        "the table counts only those.\n\n"
    )
    near = (
        "of an event active at the end, where it is then"
        if config.field in TIMED_KINDS
        else "of the global minimum"
    )
    legend = (
        "Successes are robots that declared success by the end, out of robots x runs; "
        f"successes_near_min are those within 66 mm {near}. Times are means over "
        "the runs in which the first robot, and half the swarm, declared success.\n\n"
    )
    md_path.write_text(title + note + legend + markdown_table(summary))
    config_path = out / "study.json"
    config_path.write_text(config.model_dump_json(indent=2) + "\n")
    written += [runs_path, samples_path, csv_path, md_path, config_path]
    figures = out / "figures"
    figure = figures / f"convergence_{config.field}.png"
    convergence_figure(result.samples, figure, config.field)
    written.append(figure)
    if config.field == "rastrigin":
        minima = figures / "minima_rastrigin.png"
        minima_figure(result.runs, minima)
        written.append(minima)
    remove_stale_figures(figures, written)
    return written


RESULT_FILES = ("runs.parquet", "samples.parquet", "summary.csv", "summary.md")


def remove_outputs(out: Path) -> None:
    """Delete the results a run wrote under ``out`` (tables, summaries, figures), for a study
    stopped at once: none then describes fewer runs than its parts hold (study.json stays)."""
    for name in RESULT_FILES:
        (out / name).unlink(missing_ok=True)
    remove_stale_figures(out / "figures", [])


def remove_stale_figures(folder: Path, written: list[Path]) -> None:
    """Delete the study's figures that an earlier study left in ``folder`` and this one did
    not draw (another field's convergence, the Rastrigin minima), so all figures are current."""
    names = {f"convergence_{field}.png" for field in FIELD_DURATION_S} | {"minima_rastrigin.png"}
    for name in names - {path.name for path in written}:
        (folder / name).unlink(missing_ok=True)

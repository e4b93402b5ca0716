"""The robustness study: success against the swarm's motor spread, uncalibrated.

At spread s every robot's speed and its two pivot rates are the preset's times factors drawn
uniformly in [1 - s, 1 + s] (``MotionConfig.spread_shape = "uniform"``, from the run's seed),
while its program keeps the nominal motor values, as robots that were never calibrated. Each
spread is the study (its algorithms, conditions and runs) rerun with the same seeds, so the
spreads meet the same initial swarms. The success rate is the mean over runs of the share of
robots that declared success; its Monte-Carlo standard error is over runs (robots of one run
do not succeed independently). With an output folder each spread keeps its finished chunks
under ``spreads/sNN/parts``, so the study run again computes only the chunks missing.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from sim_backend.executors.base import Executor
from sim_backend.executors.parts import PARTS_FOLDER, PartStore
from sim_backend.study.config import StudyConfig
from sim_backend.study.runner import RESULT_TABLES, StudyResult, finished_robot_ticks, run_study
from sim_backend.study.runner import total_robot_ticks as study_robot_ticks
from sim_backend.study.sensitivity import POOLED, baseline, run_fractions
from sim_backend.study.summary import markdown_table, summarise

SPREADS_FOLDER = "spreads"


def spread_label(spread: float) -> str:
    """A spread's folder name, e.g. ``s20`` for 0.2 (percent, as few digits as needed)."""
    return f"s{100 * spread:g}"


def spread_study(study: StudyConfig, spread: float) -> StudyConfig:
    """The study with every robot's speed and pivot-rate factors uniform in [1-s, 1+s]."""
    base = baseline(study)
    motion = base.world.motion.model_copy(
        update=dict(speed_spread=spread, turn_spread=spread, spread_shape="uniform")
    )
    return base.model_copy(update={"world": base.world.model_copy(update={"motion": motion})})


def spread_store(out: Path, study: StudyConfig, spread: float) -> PartStore:
    """The part store of one spread under the study's folder (other settings refused)."""
    return PartStore.open(
        out / SPREADS_FOLDER / spread_label(spread) / PARTS_FOLDER,
        study.model_dump(mode="json"),
        RESULT_TABLES,
        what=f"--out {out}: spread {100 * spread:g}%",
    )


@dataclass(frozen=True)
class RobustnessResult:
    """The table (long form: algorithm x spread x condition, and pooled) and each finished
    spread's study result."""

    table: pd.DataFrame
    results: dict[float, StudyResult]
    complete: bool


def rate_rows(result: StudyResult, spread: float) -> pd.DataFrame:
    """Per algorithm and condition, and pooled over conditions: runs, success rate (percent of
    robots, mean over runs) and its Monte-Carlo standard error."""
    fractions = run_fractions(result.runs)
    pooled = (
        fractions.groupby(["algorithm", "run"], sort=False)["fraction"]
        .mean()
        .reset_index()
        .assign(distance_noise=np.nan, msg_success=np.nan)
    )
    rows = []
    for frame, keys in ((fractions, ["algorithm", "distance_noise", "msg_success"]),
                        (pooled, ["algorithm"])):  # fmt: skip
        for _, group in frame.groupby(keys, sort=False):
            first = group.iloc[0]
            values = group["fraction"].to_numpy(float)
            se = values.std(ddof=1) / np.sqrt(values.size) if values.size > 1 else np.nan
            rows.append(
                dict(
                    algorithm=first["algorithm"],
                    spread_pct=100.0 * spread,
                    condition=POOLED
                    if len(keys) == 1
                    else f"noise {first['distance_noise']:g} mm, success {first['msg_success']:g}",
                    distance_noise=first["distance_noise"],
                    msg_success=first["msg_success"],
                    runs=int(values.size),
                    success_pct=100.0 * values.mean(),
                    se_pct=100.0 * se,
                )
            )
    return pd.DataFrame(rows)


def run_robustness(
    study: StudyConfig,
    spreads: Sequence[float],
    progress: Callable[[int], None] | None = None,
    stop: Callable[[], bool] | None = None,
    *,
    executor: Executor | None = None,
    out: Path | None = None,
) -> RobustnessResult | None:
    """Run the study at every spread on ``executor`` (default: this process); with ``out``
    each spread's finished chunks are kept there and reused. When ``stop()`` turns true the
    finished spreads are kept (None: none had)."""
    results: dict[float, StudyResult] = {}
    complete = True
    for spread in spreads:
        variant = spread_study(study, spread)
        store = None if out is None else spread_store(out, variant, spread)
        result = run_study(variant, progress, stop, executor=executor, store=store)
        if result is None or not result.complete:
            complete = False
            break
        results[spread] = result
    if not results:
        return None
    table = pd.concat([rate_rows(r, s) for s, r in results.items()], ignore_index=True)
    return RobustnessResult(table=table, results=results, complete=complete)


def total_robustness_ticks(study: StudyConfig, spreads: Sequence[float]) -> int:
    """The size of every spread's study together in robot-ticks (for progress bars)."""
    return len(spreads) * study_robot_ticks(study)


def finished_robustness_ticks(study: StudyConfig, spreads: Sequence[float], out: Path) -> int:
    """The robot-ticks of the spreads' chunks already under ``out`` (a resumed study's head
    start); refuses a folder of other settings up front."""
    total = 0
    for spread in spreads:
        variant = spread_study(study, spread)
        total += finished_robot_ticks(variant, spread_store(out, variant, spread))
    return total


def robustness_markdown(table: pd.DataFrame, condition: str = POOLED) -> str:
    """One condition's rows (default: pooled) as a Markdown table: a row per algorithm, a
    column per spread, each cell the success rate ± its standard error (percent)."""
    rows = table[table["condition"] == condition]
    spreads = list(dict.fromkeys(rows["spread_pct"]))
    header = "| algorithm | " + " | ".join(f"spread {s:g}%" for s in spreads) + " |"
    lines = [header, "|---|" + "|".join("---" for _ in spreads) + "|"]
    for algorithm, group in rows.groupby("algorithm", sort=False):
        by_spread = group.set_index("spread_pct")
        cells = [
            f"{by_spread.at[s, 'success_pct']:.1f} ± {by_spread.at[s, 'se_pct']:.1f}"
            for s in spreads
        ]
        lines.append(f"| {algorithm} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def robustness_figure(table: pd.DataFrame, path: Path) -> None:
    """Success rate against spread, a line per algorithm with ± standard-error bars; a panel
    per condition, then the pooled one."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    conditions = list(dict.fromkeys(table["condition"]))
    if len(conditions) == 2:  # one condition: its pooled panel says the same
        conditions = conditions[:1]
    fig, axes = plt.subplots(
        1, len(conditions), figsize=(4.4 * len(conditions), 3.6), sharey=True, squeeze=False
    )
    for ax, condition in zip(axes[0], conditions, strict=True):
        rows = table[table["condition"] == condition]
        for algorithm, group in rows.groupby("algorithm", sort=False):
            ax.errorbar(
                group["spread_pct"], group["success_pct"], yerr=group["se_pct"],
                marker="o", capsize=3, label=algorithm,
            )  # fmt: skip
        ax.set_title("pooled over conditions" if condition == POOLED else condition, fontsize=9)
        ax.set_xlabel("motor spread (%)")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("robots that declared success (%)")
    axes[0][-1].legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_robustness(result: RobustnessResult, study: StudyConfig, out: Path) -> list[Path]:
    """robustness.csv, summary.md, figures/robustness.png, study.json, and each spread's
    summary under spreads/sNN/."""
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "robustness.csv"
    result.table.to_csv(csv_path, index=False)
    md_path = out / "summary.md"
    note = "" if result.complete else "**Interrupted**: only the finished spreads are listed.\n\n"
    conditions = [c for c in dict.fromkeys(result.table["condition"]) if c != POOLED]
    sections = [f"## {c}\n\n" + robustness_markdown(result.table, c) for c in conditions]
    md_path.write_text(
        f"# Robustness: {study.field} field, {study.duration:g} s, {study.runs} runs of "
        f"{study.robots} robots\n\n"
        + note
        + "Each robot's speed and pivot rates are the preset's times factors uniform in "
        "[1 - spread, 1 + spread], its motor values uncalibrated. Success rate: percent of "
        "robots that declared success by the end, mean over runs, ± its Monte-Carlo standard "
        "error.\n\n## Pooled over the conditions\n\n"
        + robustness_markdown(result.table)
        + "\n"
        + "\n".join(sections)
    )
    config_path = out / "study.json"
    config_path.write_text(baseline(study).model_dump_json(indent=2) + "\n")
    figure = out / "figures" / "robustness.png"
    robustness_figure(result.table, figure)
    written = [csv_path, md_path, config_path, figure]
    for spread, variant in result.results.items():
        folder = out / SPREADS_FOLDER / spread_label(spread)
        folder.mkdir(parents=True, exist_ok=True)
        summary = summarise(variant.runs)
        summary.to_csv(folder / "summary.csv", index=False)
        (folder / "summary.md").write_text(markdown_table(summary))
        written += [folder / "summary.csv", folder / "summary.md"]
    return written

"""What each modelling choice does: the study rerun with one rule switched at a time.

The baseline is the study's world under its rule set (ours or Kilombo's). Each variant
switches one rule (``sim_backend.world.rules.RULE_FIELDS``) to the other rule set's choice,
or who transmits (every robot or, as the published code, only uid 0), or the message model
to the measured one, or the success counters from loops to kilo_ticks (with the other set's
time step when ours is one tick); the last variant takes every rule of the other set at once. Every
variant runs the same seeds, so its runs pair with the baseline's. The success rate of an
algorithm is the mean over runs of the share of robots that declared success (averaged over
the conditions for the pooled rows); its Monte-Carlo standard error, and that of the change
against the baseline (from the paired per-run differences), are over runs, since robots of
one run do not succeed independently. The variants' chunks run through one executor; with
an output folder each variant keeps its finished chunks under ``variants/NAME/parts``, so the
table run again computes only the chunks missing.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from sim_backend.executors.base import Executor
from sim_backend.executors.parts import PARTS_FOLDER, PartStore
from sim_backend.study.config import StudyConfig
from sim_backend.study.runner import (
    RESULT_TABLES,
    StudyResult,
    finished_robot_ticks,
    run_study,
    total_robot_ticks,
)
from sim_backend.study.summary import markdown_table, summarise
from sim_backend.world.rules import RULE_FIELDS, RULE_SETS, apply_preset, resolve_rules, set_rule

RULE_LABELS = {
    "motors": "motors and pivot geometry",
    "contacts": "collisions",
    "walls": "walls",
    "time_step_s": "time step",
    "period_ticks": "message period and phase",
    "distance_estimate": "distance floor",
    "delivery": "message delivery (CRC, inbox)",
}
KEYS = ["algorithm", "distance_noise", "msg_success"]
POOLED = "all"


@dataclass(frozen=True)
class Variant:
    """One study of the sensitivity table: a name, what it switches, its configuration."""

    name: str
    label: str
    study: StudyConfig


def baseline(study: StudyConfig) -> StudyConfig:
    """The study with its preset folded into its world (so that variants start from it)."""
    world = study.world if study.preset is None else apply_preset(study.world, study.preset)
    return study.model_copy(update={"world": world, "preset": None})


def variants(study: StudyConfig) -> list[Variant]:
    """The baseline and one variant per switch, then every rule of the other set at once."""
    base = baseline(study)
    world = base.world
    other = "station" if world.rules == "kilombo" else "kilombo"
    switched = RULE_SETS[other]
    out = [Variant("baseline", f"baseline ({world.rules} rules)", base)]
    for key in RULE_FIELDS:
        value = switched[key]
        label = f"{RULE_LABELS[key]} -> {other}'s ({value})"
        out.append(Variant(key, label, _with_world(base, set_rule(world, key, value))))
    transmitters = "all" if base.transmitters == "uid0" else "uid0"
    out.append(
        Variant(
            "transmitters",
            f"who transmits -> {transmitters}",
            base.model_copy(update={"transmitters": transmitters}),
        )
    )
    model = "disc" if world.comms.comm_model == "measured" else "measured"
    comms = world.comms.model_copy(update={"comm_model": model})
    out.append(
        Variant(
            "comm_model",
            f"message model -> {model}",
            _with_world(base, world.model_copy(update={"comms": comms})),
        )
    )
    out.append(_counters(base, switched["time_step_s"]))
    every = world.model_copy(update={"rules": other})
    for key in RULE_FIELDS:
        every = set_rule(every, key, None)
    out.append(Variant(other, f"every rule {other}'s", _with_world(base, every)))
    return out


def _counters(base: StudyConfig, other_step) -> Variant:
    """Success counters by kilo_ticks instead of loops (or back); under a time step of one
    tick the two agree, so the variant takes the other set's step too."""
    count = "loops" if base.count == "ticks" else "ticks"
    world = base.world
    label = f"success counters -> {count}"
    if resolve_rules(world).time_step_s is None:
        world = set_rule(world, "time_step_s", other_step)
        label += f", with time step {other_step}"
    return Variant("count", label, base.model_copy(update={"count": count, "world": world}))


def _with_world(study: StudyConfig, world) -> StudyConfig:
    return study.model_copy(update={"world": world})


def run_fractions(runs: pd.DataFrame) -> pd.DataFrame:
    """Per algorithm, condition and run: the share of robots that declared success."""
    return (
        runs.groupby([*KEYS, "run"], sort=False)["success"].mean().rename("fraction").reset_index()
    )


def _rate(frame: pd.DataFrame, column: str) -> tuple[float, float]:
    """Mean over runs and its standard error (percent)."""
    values = frame[column].to_numpy(float)
    se = values.std(ddof=1) / np.sqrt(values.size) if values.size > 1 else np.nan
    return 100.0 * values.mean(), 100.0 * se


def compare(variant: pd.DataFrame, base: pd.DataFrame) -> pd.DataFrame:
    """Rows per algorithm and condition (and pooled over conditions): rate, its standard
    error, and the change against the baseline with the standard error of the paired change."""
    paired = variant.merge(base, on=[*KEYS, "run"], suffixes=("", "_base"))
    paired["change"] = paired["fraction"] - paired["fraction_base"]
    pooled = (
        paired.groupby(["algorithm", "run"], sort=False)[["fraction", "change"]]
        .mean()
        .reset_index()
        .assign(distance_noise=np.nan, msg_success=np.nan)
    )
    rows = []
    for frame, keys in ((paired, KEYS), (pooled, ["algorithm"])):
        for _, group in frame.groupby(keys, sort=False):
            first = group.iloc[0]
            pooled_row = keys != KEYS
            rate, se = _rate(group, "fraction")
            change, change_se = _rate(group, "change")
            rows.append(
                dict(
                    algorithm=first["algorithm"],
                    condition=POOLED
                    if pooled_row
                    else f"noise {first['distance_noise']:g} mm, success {first['msg_success']:g}",
                    distance_noise=first["distance_noise"],
                    msg_success=first["msg_success"],
                    runs=int(group["run"].nunique()),
                    success_pct=rate,
                    se_pct=se,
                    change_pct=change,
                    change_se_pct=change_se,
                )
            )
    return pd.DataFrame(rows)


@dataclass(frozen=True)
class SensitivityResult:
    """The table (long form) and each finished variant's study result."""

    table: pd.DataFrame
    results: dict[str, StudyResult]
    complete: bool


# The order variants run in: those that explain most first, so that an interrupted table
# keeps them (the table lists them in the order of ``variants``).
RUN_FIRST = (
    "baseline",
    "station",
    "kilombo",
    "transmitters",
    "walls",
    "time_step_s",
    "contacts",
    "count",
)


def _run_order(names: list[str]) -> list[str]:
    first = [name for name in RUN_FIRST if name in names]
    return first + [name for name in names if name not in first]


def variant_store(out: Path, variant: Variant) -> PartStore:
    """The part store of one variant under the table's folder (other settings refused)."""
    return PartStore.open(
        out / "variants" / variant.name / PARTS_FOLDER,
        variant.study.model_dump(mode="json"),
        RESULT_TABLES,
        what=f"--out {out}: variant {variant.name}",
    )


def run_sensitivity(
    study: StudyConfig,
    progress: Callable[[int], None] | None = None,
    finished: Callable[[SensitivityResult], None] | None = None,
    stop: Callable[[], bool] | None = None,
    *,
    executor: Executor | None = None,
    out: Path | None = None,
) -> SensitivityResult | None:
    """Run every variant on ``executor`` (default: this process) and tabulate them; with
    ``out``, each variant's finished chunks are kept there and reused. ``finished`` gets the
    table so far after each variant; when ``stop()`` turns true the finished variants are
    kept (None: none had)."""
    planned = variants(study)
    by_name = {variant.name: variant for variant in planned}
    results: dict[str, StudyResult] = {}
    tables: dict[str, pd.DataFrame] = {}
    base_fractions = None
    complete = True
    for name in _run_order(list(by_name)):
        variant = by_name[name]
        store = None if out is None else variant_store(out, variant)
        result = run_study(variant.study, progress, stop, executor=executor, store=store)
        if result is None or not result.complete:
            complete = False
            break
        results[name] = result
        fractions = run_fractions(result.runs)
        if base_fractions is None:
            base_fractions = fractions
        table = compare(fractions, base_fractions)
        table.insert(0, "switch", variant.label)
        table.insert(0, "variant", name)
        tables[name] = table
        if finished is not None and len(tables) < len(planned):
            finished(_collect(planned, tables, results, False))
    if not tables:
        return None
    return _collect(planned, tables, results, complete)


def _collect(planned, tables, results, complete) -> SensitivityResult:
    """The finished variants' rows in the table's order."""
    order = [variant.name for variant in planned if variant.name in tables]
    return SensitivityResult(
        table=pd.concat([tables[name] for name in order], ignore_index=True),
        results={name: results[name] for name in order},
        complete=complete,
    )


def total_sensitivity_ticks(study: StudyConfig) -> int:
    """The size of every variant together in robot-ticks (for progress bars)."""
    return len(variants(study)) * total_robot_ticks(study)


def finished_sensitivity_ticks(study: StudyConfig, out: Path) -> int:
    """The robot-ticks of the variants' chunks already under ``out`` (a resumed table's head
    start)."""
    return sum(
        finished_robot_ticks(variant.study, variant_store(out, variant))
        for variant in variants(study)
    )


def sensitivity_markdown(table: pd.DataFrame) -> str:
    """The pooled rows as a Markdown table: a row per switch, per algorithm the success rate
    with its standard error and the change against the baseline with its standard error."""
    pooled = table[table["condition"] == POOLED]
    algorithms = list(dict.fromkeys(pooled["algorithm"]))
    header = "| switch | " + " | ".join(f"{a} % (change)" for a in algorithms) + " |"
    rule = "|---|" + "|".join("---" for _ in algorithms) + "|"
    lines = [header, rule]
    for variant, rows in pooled.groupby("variant", sort=False):
        cells = []
        for algorithm in algorithms:
            row = rows[rows["algorithm"] == algorithm].iloc[0]
            cell = f"{row.success_pct:.1f} ± {row.se_pct:.1f}"
            if variant != "baseline":
                cell += f" ({row.change_pct:+.1f} ± {row.change_se_pct:.1f})"
            cells.append(cell)
        lines.append(f"| {rows['switch'].iloc[0]} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_sensitivity(result: SensitivityResult, study: StudyConfig, out: Path) -> list[Path]:
    """sensitivity.csv and .md, study.json, and each variant's summary under variants/."""
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "sensitivity.csv"
    result.table.to_csv(csv_path, index=False)
    md_path = out / "sensitivity.md"
    note = "" if result.complete else "Interrupted: only the finished variants are listed.\n\n"
    md_path.write_text(
        f"# Sensitivity: {study.field} field, {study.duration:g} s, {study.runs} runs\n\n"
        + note
        + "Success rate: percent of robots that declared success by the end, mean over runs "
        "and the study's conditions, ± its Monte-Carlo standard error; in brackets the change "
        "against the baseline ± the standard error of the paired change.\n\n"
        + sensitivity_markdown(result.table)
    )
    config_path = out / "study.json"
    config_path.write_text(baseline(study).model_dump_json(indent=2) + "\n")
    written = [csv_path, md_path, config_path]
    for name, variant in result.results.items():
        folder = out / "variants" / name
        folder.mkdir(parents=True, exist_ok=True)
        summary = summarise(variant.runs)
        summary.to_csv(folder / "summary.csv", index=False)
        (folder / "summary.md").write_text(markdown_table(summary))
        written += [folder / "summary.csv", folder / "summary.md"]
    return written

"""The study's figures (matplotlib, Agg): convergence per algorithm, Rastrigin minima bars."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from sim_backend.study.summary import minima_counts

MINIMA_LABELS = ["global", "+x", "-x", "+y", "-y", "+x+y", "-x+y", "+x-y", "-x-y"]


def _condition_extremes(samples: pd.DataFrame) -> list[tuple[float, float]]:
    """The ideal condition (least noise, best success) and the worst (most noise, least success)."""
    conditions = samples[["distance_noise", "msg_success"]].drop_duplicates()
    ideal = conditions.sort_values(["distance_noise", "msg_success"], ascending=[True, False]).iloc[
        0
    ]
    worst = conditions.sort_values(["msg_success", "distance_noise"], ascending=[True, False]).iloc[
        0
    ]
    picks = [tuple(ideal), tuple(worst)]
    return list(dict.fromkeys(picks))


def convergence_figure(samples: pd.DataFrame, path: Path, field: str) -> None:
    """A panel per algorithm: the swarm's best and mean true field over time, ideal vs worst
    condition, as the mean across runs with a 10th-90th percentile band.

    An interrupted study may lack an algorithm's runs in one of the two conditions: that
    panel draws what finished, and says so when it has neither.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    algorithms = list(dict.fromkeys(samples["algorithm"]))
    fig, axes = plt.subplots(
        1, len(algorithms), figsize=(4.2 * len(algorithms), 3.6), sharey=True, squeeze=False
    )
    colours = ["tab:blue", "tab:red"]
    extremes = _condition_extremes(samples)
    for ax, algorithm in zip(axes[0], algorithms, strict=True):
        drawn = 0
        for colour, (noise, success) in zip(colours, extremes, strict=False):
            part = samples[
                (samples["algorithm"] == algorithm)
                & (samples["distance_noise"] == noise)
                & (samples["msg_success"] == success)
            ]
            if part.empty:
                continue
            drawn += 1
            for column, style in (("best", "-"), ("mean", "--")):
                _band(
                    ax,
                    part,
                    column,
                    style,
                    colour,
                    f"{column}, noise {noise:g} mm, success {success:g}",
                )
        if not drawn:
            ax.text(
                0.5,
                0.5,
                "no finished runs in\nthese conditions",
                ha="center",
                va="center",
                transform=ax.transAxes,
            )
        ax.set_title(algorithm.upper())
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel(f"true {field} field at the robots")
    labelled = {}
    for ax in axes[0]:
        handles, labels = ax.get_legend_handles_labels()
        labelled.update(zip(labels, handles, strict=True))
    if labelled:
        axes[0][-1].legend(list(labelled.values()), list(labelled), fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _band(ax, part: pd.DataFrame, column: str, style: str, colour: str, label: str) -> None:
    """The mean over runs of ``column`` against time, with its 10th-90th percentile band."""
    table = part.pivot(index="run", columns="t_s", values=column)
    t = table.columns.to_numpy(float)
    values = table.to_numpy()
    ax.plot(t, values.mean(axis=0), style, color=colour, label=label)
    low, high = np.percentile(values, [10, 90], axis=0)
    ax.fill_between(t, low, high, color=colour, alpha=0.15 if column == "best" else 0.07)


def minima_figure(runs: pd.DataFrame, path: Path) -> None:
    """A panel per algorithm: for each of the nine minima, the robots nearest to it split into
    declared success within 66 mm, success farther away, and no success (all conditions)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    counts = minima_counts(runs)
    algorithms = list(dict.fromkeys(runs["algorithm"]))
    fig, axes = plt.subplots(
        1, len(algorithms), figsize=(4.2 * len(algorithms), 3.6), sharey=True, squeeze=False
    )
    for ax, algorithm in zip(axes[0], algorithms, strict=True):
        part = counts.loc[counts["algorithm"] == algorithm, ["nearest_min", "near", "far", "none"]]
        part = part.set_index("nearest_min").reindex(range(9), fill_value=0)
        index = np.arange(9)
        bottom = np.zeros(9)
        for column, colour, label in (
            ("near", "tab:green", "success near it"),
            ("far", "tab:orange", "success farther"),
            ("none", "tab:gray", "no success"),
        ):
            values = part[column].to_numpy(float)
            ax.bar(index, values, bottom=bottom, color=colour, label=label)
            bottom += values
        ax.set_xticks(index, MINIMA_LABELS, rotation=60, fontsize=7)
        ax.set_title(algorithm.upper())
    axes[0][0].set_ylabel("robots (all runs and conditions)")
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)

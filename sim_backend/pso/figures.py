"""The study's quad charts: per function, progression with 10/90 percentile bars and an inset
histogram of final distances; PSO column vs NPSO column, one row per noise level."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

ALGORITHM_LABELS = {"pso": "PSO (global best)", "npso": "NPSO (neighbourhood)"}


def progression_band(progressions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean, 10th and 90th percentile of f(best) per iteration, over runs (runs, iterations+1)."""
    return (
        progressions.mean(axis=0),
        np.percentile(progressions, 10, axis=0),
        np.percentile(progressions, 90, axis=0),
    )


def quad_chart(runs: pd.DataFrame, function: str, distance_unit: str, path: Path) -> Path:
    """Draw one function's chart from the runs table and save it as a PNG."""
    rows = runs[runs["function"] == function]
    noises = sorted(rows["noise"].unique())
    algorithms = [a for a in ("pso", "npso") if a in set(rows["algorithm"])]
    fig, axes = plt.subplots(
        len(noises),
        len(algorithms),
        figsize=(5.2 * len(algorithms), 3.4 * len(noises)),
        squeeze=False,
        sharex=True,
    )
    top = float(np.max(np.stack(rows["progression"].to_numpy()))) if len(rows) else 1.0
    for r, noise in enumerate(noises):
        for c, algorithm in enumerate(algorithms):
            cell = rows[(rows["noise"] == noise) & (rows["algorithm"] == algorithm)]
            _panel(axes[r, c], cell, distance_unit, top)
            axes[r, c].set_title(
                f"{ALGORITHM_LABELS[algorithm]}, noise sigma = {noise:g}", fontsize=9
            )
            if c == 0:
                axes[r, c].set_ylabel("f(best), true")
            if r == len(noises) - 1:
                axes[r, c].set_xlabel("iteration")
    fig.suptitle(
        f"{function.capitalize()}: progression (mean, 10/90 percentiles) and final distances"
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _panel(ax: plt.Axes, cell: pd.DataFrame, distance_unit: str, top: float) -> None:
    """One scenario: progression band on a symmetric-log axis, histogram inset."""
    progressions = np.stack(cell["progression"].to_numpy())
    mean, low, high = progression_band(progressions)
    iterations = np.arange(len(mean))
    ax.plot(iterations, mean, color="tab:blue", lw=1.4, label="mean")
    step = max(1, len(mean) // 20)
    marks = iterations[::step]
    ax.vlines(marks, low[::step], high[::step], color="tab:gray", lw=0.8, label="10-90 percentile")
    ax.plot(marks, low[::step], "_", color="tab:gray", ms=5)
    ax.plot(marks, high[::step], "_", color="tab:gray", ms=5)
    ax.set_yscale("symlog", linthresh=1e-3)
    ax.set_ylim(0, max(top, 1e-2) * 1.5)
    ax.grid(alpha=0.3)
    inset = ax.inset_axes([0.56, 0.52, 0.41, 0.42])
    inset.hist(cell["distance"].to_numpy(), bins=20, color="tab:orange")
    inset.set_title(f"final distance ({distance_unit})", fontsize=7)
    inset.tick_params(labelsize=6)

"""The sweep's figures: each metric against each swept parameter, a line per other setting."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

METRIC_LABELS = {
    "success_pct": "declared success (% of robots)",
    "near_min_pct": "succeeded near the minimum (%)",
    "t_first_success_s": "first success (s)",
    "t_half_success_s": "half the swarm succeeded (s)",
}
MAX_LEGEND = 12  # more lines than this are drawn without a legend


def parameter_figure(table: pd.DataFrame, parameter: str, others: list[str], path: Path) -> Path:
    """A panel per metric against ``parameter``; one line per combination of ``others``
    (the other columns that vary between rows)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    column = table[parameter]
    values = list(dict.fromkeys(column))
    numeric = pd.api.types.is_numeric_dtype(column) and not pd.api.types.is_bool_dtype(column)
    order = sorted(values) if numeric else values
    position = {value: k for k, value in enumerate(order)}
    fig, axes = plt.subplots(2, 2, figsize=(11, 8), squeeze=False)
    groups = list(table.groupby(others, sort=False)) if others else [((), table)]
    for ax, metric in zip(axes.ravel(), METRIC_LABELS, strict=True):
        for key, group in groups:
            rows = group.assign(_x=group[parameter].map(lambda v: v if numeric else position[v]))
            rows = rows.sort_values("_x")
            label = ", ".join(f"{o}={v}" for o, v in zip(others, np.atleast_1d(key), strict=True))
            ax.plot(rows["_x"], rows[metric], marker="o", label=label or None)
        if table[metric].isna().all():
            ax.text(0.5, 0.5, "no run had this event", ha="center", transform=ax.transAxes)
        ax.set_xlabel(parameter)
        ax.set_ylabel(METRIC_LABELS[metric])
        if not numeric:
            ax.set_xticks(range(len(order)), [str(v) for v in order])
        ax.grid(alpha=0.3)
    if others and len(groups) <= MAX_LEGEND:
        axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"Sweep: each metric against {parameter}")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path

"""The report's figures (PNG, matplotlib's Agg backend), one function per figure.

trajectories.png: real paths (solid) over the median simulated run (dashed), per uid colour,
with the final envelope; convergence.png: the swarm's best and mean true field, real against
the ensemble mean and 10-90% band; envelope.png: per-robot share inside the envelope, and
over time the share of robots inside; motion.png: measured straight speed and left and right
pivot rates per robot against the model; final_positions.png: final positions and the Wasserstein
baseline with the real value.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from station.procedures.matching.arena import field_grid
from station.procedures.matching.colours import uid_colours_float

if TYPE_CHECKING:
    from station.procedures.matching.compare import MatchResult

FIGURE_NAMES = ("trajectories", "convergence", "envelope", "motion", "final_positions")
DPI = 110
FIELD_MM_PER_PX = 8.0


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _arena(ax, result: MatchResult) -> None:
    """The field as filled contours, the arena's outline, the minimum and success radius."""
    context = result.context
    xs, ys, values = field_grid(context, FIELD_MM_PER_PX)
    ax.contourf(xs, ys, values, levels=12, cmap="Greys_r", alpha=0.35)
    width, height = context.arena_mm
    ax.plot(
        [-width / 2, width / 2, width / 2, -width / 2, -width / 2],
        [-height / 2, -height / 2, height / 2, height / 2, -height / 2],
        color="black",
        lw=1,
    )
    mx, my = context.minimum_mm
    ax.add_patch(
        _circle((mx, my), context.success_radius_mm, ec="tab:green", fc="none", lw=1.2, ls=":")
    )
    ax.plot([mx], [my], marker="*", color="tab:green", ms=10)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")


def _circle(centre, radius, **style):
    from matplotlib.patches import Circle

    return Circle(centre, radius, **style)


def _circles(ax, x: np.ndarray, y: np.ndarray, radius: np.ndarray, colours: np.ndarray) -> None:
    """Unfilled circles (mm) in one collection."""
    from matplotlib.collections import EllipseCollection

    keep = np.isfinite(x) & np.isfinite(y) & np.isfinite(radius)
    ax.add_collection(
        EllipseCollection(
            2 * radius[keep], 2 * radius[keep], np.zeros(keep.sum()), units="xy",
            offsets=np.column_stack([x[keep], y[keep]]), offset_transform=ax.transData,
            facecolors="none", edgecolors=colours[keep], linewidths=0.8, alpha=0.7,
        )
    )  # fmt: skip


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    _pyplot().close(fig)
    return path


def trajectories_figure(result: MatchResult, path: Path) -> Path:
    """Real paths (solid) and the median simulated run (dashed), one colour per uid."""
    plt = _pyplot()
    aligned, envelope = result.aligned, result.envelope
    colours = uid_colours_float(aligned.uid)
    fig, ax = plt.subplots(figsize=(8.5, 7))
    _arena(ax, result)
    run = envelope.median_run
    ax.set_prop_cycle(color=colours)
    ax.plot(aligned.sim.x_mm[run], aligned.sim.y_mm[run], ls="--", lw=0.9, alpha=0.8)
    ax.set_prop_cycle(color=colours)
    ax.plot(aligned.real.x_mm[0], aligned.real.y_mm[0], lw=1.3)
    series = envelope.series
    _circles(ax, series.median_x_mm[-1], series.median_y_mm[-1], series.radius_mm[-1], colours)
    known = aligned.real.known[0]
    first = np.argmax(known, axis=0)
    columns = np.arange(len(aligned.uid))
    starts = np.column_stack(
        [aligned.real.x_mm[0, first, columns], aligned.real.y_mm[0, first, columns]]
    )
    for uid, start in zip(aligned.uid, starts, strict=True):  # text labels, one call each
        if np.all(np.isfinite(start)):
            ax.annotate(str(int(uid)), start, fontsize=7)
    ax.set_title(
        f"real (solid) and median simulated run {int(aligned.sim_runs[run])} (dashed); "
        f"final {100 * envelope.coverage:.0f}% envelopes",
        fontsize=9,
    )
    fig.tight_layout()
    return _save(fig, path)


def convergence_figure(result: MatchResult, path: Path) -> Path:
    """The swarm's best and mean true field over time: real against the ensemble band."""
    plt = _pyplot()
    t, conv = result.aligned.t_s, result.swarm.convergence
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharex=True)
    for ax, real, band, name in (
        (axes[0], conv.real_best, conv.best_band, "swarm best (lowest)"),
        (axes[1], conv.real_mean, conv.mean_band, "swarm mean"),
    ):
        ax.fill_between(t, band[1], band[2], color="tab:blue", alpha=0.2, label="ensemble 10-90%")
        ax.plot(t, band[0], color="tab:blue", label="ensemble mean")
        ax.plot(t, real, color="tab:red", label="real")
        ax.set_title(f"true field at the robots: {name}", fontsize=10)
        ax.set_xlabel("time from RUN (s)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("field value")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def envelope_figure(result: MatchResult, path: Path) -> Path:
    """Per-robot share of time inside the envelope (members' median as a tick), and over
    time the share of robots inside."""
    plt = _pyplot()
    envelope, aligned = result.envelope, result.aligned
    robots = envelope.robots
    fig, axes = plt.subplots(2, 1, figsize=(11, 6.5), gridspec_kw={"height_ratios": [3, 2]})
    x = np.arange(len(robots.uid))
    worst = np.isin(robots.uid, envelope.most_divergent)
    axes[0].bar(x, robots.share_inside, color=np.where(worst, "tab:red", "tab:blue"))
    axes[0].plot(x, robots.member_share_median, "k_", ms=12, label="simulated copies (median)")
    axes[0].axhline(envelope.coverage, color="grey", ls="--", lw=1, label="coverage")
    axes[0].set_xticks(x, [str(int(u)) for u in robots.uid], fontsize=7)
    axes[0].set_xlabel("uid (red: most divergent)")
    axes[0].set_ylabel("share of time inside")
    axes[0].set_ylim(0, 1.05)
    axes[0].legend(fontsize=8, loc="lower right")
    axes[1].plot(aligned.t_s, envelope.robots_inside, color="tab:blue")
    axes[1].axhline(envelope.coverage, color="grey", ls="--", lw=1)
    axes[1].set_ylim(0, 1.05)
    axes[1].set_xlabel("time from RUN (s)")
    axes[1].set_ylabel("robots inside")
    axes[1].grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def motion_figure(result: MatchResult, path: Path) -> Path:
    """Measured straight speed and left and right pivot rates per robot (bars) against the
    model (ticks) and the same measurement on simulated runs (dots)."""
    plt = _pyplot()
    motion = result.motion
    x = np.arange(len(motion.uid))
    fig, axes = plt.subplots(3, 1, figsize=(11, 8.5), sharex=True)
    for ax, measured, unit in (
        (axes[0], motion.straight, "straight speed (mm/s)"),
        (axes[1], motion.left, "left pivot (deg/s)"),
        (axes[2], motion.right, "right pivot (deg/s)"),
    ):
        ax.bar(x, np.nan_to_num(measured.rate), color="tab:orange", label="real, measured")
        ax.plot(x, measured.assumed, "k_", ms=14, mew=2, label="simulator assumed")
        ax.plot(x, measured.sim_rate, "o", color="tab:blue", ms=3, label="simulated, measured")
        for k, count in zip(x, measured.segments, strict=True):  # segment counts, as text
            ax.annotate(str(int(count)), (k, 0), ha="center", va="bottom", fontsize=6)
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3, axis="y")
    axes[0].legend(fontsize=8, loc="lower right")
    axes[2].set_xticks(x, [str(int(u)) for u in motion.uid], fontsize=7)
    axes[2].set_xlabel("uid (numbers at the bars' feet: segments measured)")
    fig.tight_layout()
    return _save(fig, path)


def final_positions_figure(result: MatchResult, path: Path) -> Path:
    """Final positions (real against every simulated run) and the Wasserstein baseline."""
    plt = _pyplot()
    final = result.swarm.final
    fig, axes = plt.subplots(1, 2, figsize=(12, 5), gridspec_kw={"width_ratios": [3, 2]})
    _arena(axes[0], result)
    sim = final.sim_mm.reshape(-1, 2)
    axes[0].scatter(sim[:, 0], sim[:, 1], s=4, color="tab:blue", alpha=0.25, label="simulated runs")
    axes[0].scatter(
        final.real_mm[:, 0], final.real_mm[:, 1], s=30, color=uid_colours_float(final.uid),
        edgecolor="black", lw=0.6, label="real",
    )  # fmt: skip
    axes[0].legend(fontsize=8)
    axes[0].set_title("final positions", fontsize=10)
    test = final.test
    axes[1].hist(test.baseline_mm, bins=20, color="tab:blue", alpha=0.7, label="simulated runs")
    axes[1].axvline(test.real_mm, color="tab:red", lw=2, label="real run")
    axes[1].set_xlabel("mean Wasserstein distance to the other runs (mm)")
    axes[1].set_ylabel("runs")
    axes[1].set_title(f"p-value {test.p_value:.3f}", fontsize=10)
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def write_figures(result: MatchResult, folder: Path) -> dict[str, Path]:
    """Every figure into ``folder``, by name."""
    makers = {
        "trajectories": trajectories_figure,
        "convergence": convergence_figure,
        "envelope": envelope_figure,
        "motion": motion_figure,
        "final_positions": final_positions_figure,
    }
    return {name: make(result, Path(folder) / f"{name}.png") for name, make in makers.items()}

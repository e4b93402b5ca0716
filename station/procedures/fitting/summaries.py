"""The summary statistics ``trial fit`` compares runs by, per run and robot, with matching's own
measures: final position, straight speed and pivot rates (``matching.motion``) and time to
success (``matching.swarm``).

A robot's share of time inside the ensemble's envelope (``matching.envelope``) is left out on
purpose: inside an envelope made of the simulator's own runs, a real run's share falls with
every difference the simulator does not model (the camera's error on the poses, a start known
to a millimetre or two), and ABC then reads all of it as sensor noise: on a lab with known
truths it put the light noise's 90% interval above its truth.
"""

from __future__ import annotations

import numpy as np

from station.procedures.matching.align import Aligned, Track
from station.procedures.matching.context import MatchContext, MatchSettings
from station.procedures.matching.motion import LEFT, RIGHT, STRAIGHT, segments
from station.procedures.matching.stats import group_medians
from station.procedures.matching.swarm import success_times

NAMES = (
    "final_x_mm",
    "final_y_mm",
    "speed_mm_s",
    "left_deg_s",
    "right_deg_s",
    "success_s",
    "inside",
)


def final_positions(track: Track) -> np.ndarray:
    """Each run's and robot's last known position, (runs, robots, 2) (NaN: never known)."""
    known = track.known
    last = track.x_mm.shape[1] - 1 - np.argmax(known[:, ::-1], axis=1)
    x = np.take_along_axis(track.x_mm, last[:, None], axis=1)[:, 0]
    y = np.take_along_axis(track.y_mm, last[:, None], axis=1)[:, 0]
    return np.stack([x, y], axis=-1)


def motion_figures(aligned: Aligned, track: Track, settings: MatchSettings) -> np.ndarray:
    """Each run's and robot's median straight speed, left and right pivot rate, (runs, robots, 3)."""
    runs, _, robots = track.x_mm.shape
    found = segments(aligned.t_s, track, settings, aligned.step_s)
    out = np.empty((runs, robots, 3))
    for k, kind in enumerate((STRAIGHT, LEFT, RIGHT)):  # three kinds, every run and robot at once
        mask = found.label == kind
        group = found.run[mask] * robots + found.robot[mask]
        out[..., k] = group_medians(group, found.rate[mask], runs * robots).reshape(runs, robots)
    return out


def statistics(
    aligned: Aligned,
    track: Track,
    context: MatchContext,
    settings: MatchSettings,
) -> np.ndarray:
    """Every run's statistics, (runs, robots x len(NAMES)): per robot its final position,
    motion figures and time to success (the run's end + a step when it never succeeds)."""
    end = aligned.t_s[-1] + aligned.step_s
    success = success_times(aligned.t_s, track, context, settings, aligned.step_s)
    columns = [
        final_positions(track),
        motion_figures(aligned, track, settings),
        np.where(np.isfinite(success), success, end)[..., None],
    ]
    stats = np.concatenate(columns, axis=-1)  # (runs, robots, names)
    return stats.reshape(stats.shape[0], -1)

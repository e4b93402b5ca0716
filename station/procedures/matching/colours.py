"""One colour per robot uid, the same in the figures and in the recording's /real and /sim."""

from __future__ import annotations

import numpy as np

PALETTE = np.array(
    [
        [31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189],
        [140, 86, 75], [227, 119, 194], [127, 127, 127], [188, 189, 34], [23, 190, 207],
        [174, 199, 232], [255, 187, 120], [152, 223, 138], [255, 152, 150], [197, 176, 213],
        [196, 156, 148], [247, 182, 210], [199, 199, 199], [219, 219, 141], [158, 218, 229],
    ],
    dtype=np.uint8,
)  # fmt: skip


def uid_colours(uid: np.ndarray) -> np.ndarray:
    """RGB (robots, 3) uint8 for robot uids (the palette repeats every 20 uids)."""
    return PALETTE[np.asarray(uid, dtype=np.int64) % len(PALETTE)]


def uid_colours_float(uid: np.ndarray) -> np.ndarray:
    """The same colours as matplotlib wants them, RGB in 0..1."""
    return uid_colours(uid) / 255.0

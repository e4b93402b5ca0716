"""The detection type every tag detector returns, and how two sets of detections combine.

Ids are (N,) int64 and corners (N, 4, 2) float64 pixels (pixel centres at whole
coordinates) in the order top-left, top-right, bottom-right, bottom-left of each tag's own
frame, sorted by id. ``candidates`` are quads (M, 4, 2) px that looked like a tag but did
not decode (cv2.aruco's rejected candidates): places worth a second look.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

SAME_PLACE = 0.5  # two detections closer than this share of a tag side are one place


def _no_quads() -> np.ndarray:
    return np.zeros((0, 4, 2))


@dataclass(frozen=True)
class Detections:
    """Tags found in one image: ids (N,) int64 and corners (N, 4, 2) float64 pixels, by id."""

    ids: np.ndarray
    corners: np.ndarray
    candidates: np.ndarray = field(default_factory=_no_quads)

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def centres(self) -> np.ndarray:
        """Centre (N, 2) of each tag in pixels (mean of its corners)."""
        return self.corners.mean(axis=1)

    @property
    def sides(self) -> np.ndarray:
        """Mean side (N,) of each tag in pixels."""
        return side_lengths(self.corners)

    @staticmethod
    def empty() -> Detections:
        """No tags."""
        return Detections(np.zeros(0, np.int64), np.zeros((0, 4, 2)))


def side_lengths(quads: np.ndarray) -> np.ndarray:
    """Mean side (N,) px of quads (N, 4, 2)."""
    return np.linalg.norm(quads - np.roll(quads, 1, axis=1), axis=2).mean(axis=1)


def normalise(corners: Any, ids: Any) -> Detections:
    """Detections from what ``detectMarkers`` returned in OpenCV 4.11 or 5.x, sorted by id.

    OpenCV 4.11 returns ids shaped (N, 1) and ``None`` when nothing is found; 5.x returns
    (N,) and an empty array.
    """
    if ids is None or len(ids) == 0:
        return Detections.empty()
    flat_ids = np.asarray(ids, dtype=np.int64).reshape(-1)
    quads = np.asarray(corners, dtype=np.float64).reshape(len(flat_ids), 4, 2)
    order = np.argsort(flat_ids, kind="stable")
    return Detections(flat_ids[order], quads[order])


def merge(first: Detections, second: Detections) -> Detections:
    """One set of detections from two searches, sorted by id: a tag found twice is kept once
    (the first search's), and a place where the searches read different ids is dropped
    (one of them misread it). Candidates are pooled."""
    ids = np.concatenate([first.ids, second.ids])
    corners = np.concatenate([first.corners, second.corners])
    candidates = np.concatenate([first.candidates, second.candidates])
    order = np.argsort(ids, kind="stable")
    return resolve(Detections(ids[order], corners[order], candidates))


def resolve(detections: Detections) -> Detections:
    """Drop repeats of one tag (same id, same place; the first is kept), and both tags of a
    place read with two ids."""
    if len(detections) < 2:
        return detections
    centres, sides = detections.centres, detections.sides
    apart = np.linalg.norm(centres[:, None] - centres[None, :], axis=-1)
    same_place = apart < SAME_PLACE * np.minimum(sides[:, None], sides[None, :])
    same_id = detections.ids[:, None] == detections.ids[None, :]
    repeat = np.tril(same_place & same_id, k=-1).any(axis=1)
    clash = (same_place & ~same_id).any(axis=1)
    keep = ~repeat & ~clash
    return Detections(detections.ids[keep], detections.corners[keep], detections.candidates)


def unexplained(candidates: np.ndarray, found: Detections) -> np.ndarray:
    """The candidate quads (M, 4, 2) whose centre lies on no found tag."""
    if len(candidates) == 0 or len(found) == 0:
        return candidates
    centres = candidates.mean(axis=1)
    apart = np.linalg.norm(centres[:, None] - found.centres[None, :], axis=-1)
    return candidates[~(apart < found.sides[None, :]).any(axis=1)]

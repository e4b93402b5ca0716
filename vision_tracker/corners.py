"""Sub-pixel tag corners from the tag's four edges: lines fitted to the dark-to-light edge.

A blurred corner is rounded, so methods that look at the corner itself (cornerSubPix, the
contour) pull it inwards; a straight edge's midpoint between dark and light does not move
under a symmetric blur (defocus, motion along the travel). So each side of a tag's black
square is sampled across at several points along it, the edge is placed at the centroid
of the rising intensity there, a line is fitted through those places, and each corner is
where two neighbouring lines meet. A side whose edge is not seen (a neighbour's body over
it, a highlight) keeps its line from the detector's corners.

Pixels: centres at whole coordinates; quads (N, 4, 2) in the tag's order TL, TR, BR, BL.
"""

from __future__ import annotations

import numpy as np

CELLS_36H11 = 8  # cells across a 36h11 tag's black square (6 data + the border)
ALONG = np.linspace(0.15, 0.85, 6)  # where each side is sampled, as fractions of its length
ACROSS_CELLS = 0.5  # how far the samples reach either side of the edge, in cells
ACROSS_STEPS = 9
PASSES = 3  # fits, each centring the samples on the previous one's lines
SETTLED_PX = 0.01  # no further pass once no corner moves more than this
WEAK_SIDE = 0.3  # a side with less edge than this share of its tag's strongest keeps its line
MAX_SHIFT_CELLS = 1.0  # a corner that moves farther than this keeps its detected place


def refine_edges(gray: np.ndarray, quads_px: np.ndarray, cells: int = CELLS_36H11) -> np.ndarray:
    """Corners (N, 4, 2) px of tags in a grey-scale image, refined from their edges;
    ``cells`` across a tag's black square (its family's bits a side plus 2)."""
    quads = np.asarray(quads_px, dtype=np.float64).reshape(-1, 4, 2)
    if len(quads) == 0:
        return quads.copy()
    image = np.asarray(gray)
    refined = quads
    for _ in range(PASSES):
        previous, refined = refined, _one_pass(image, refined, quads, cells)
        if np.abs(refined - previous).max() < SETTLED_PX:
            break
    return refined


def _one_pass(image: np.ndarray, quads: np.ndarray, detected: np.ndarray, cells: int):
    """One refinement: sample across every side of ``quads``, fit lines, meet them."""
    start, end = quads, np.roll(quads, -1, axis=1)  # side i runs from corner i to corner i+1
    length = np.linalg.norm(end - start, axis=-1, keepdims=True)
    along = (end - start) / np.maximum(length, 1e-9)
    normal = np.stack([along[..., 1], -along[..., 0]], axis=-1) * _outward_sign(quads)
    cell = length[:, :, 0].mean(axis=1) / cells  # (N,) px
    offsets = np.linspace(-ACROSS_CELLS, ACROSS_CELLS, ACROSS_STEPS)  # in cells
    base = start[:, :, None, :] + ALONG[None, None, :, None] * (end - start)[:, :, None, :]
    reach = offsets[None, :] * cell[:, None]  # (N, K) px
    points = base[:, :, :, None, :] + normal[:, :, None, None, :] * reach[:, None, None, :, None]
    profile = _sample(image, points)
    rise = np.maximum(np.diff(profile, axis=-1), 0.0)  # dark inside -> light outside
    middle = (offsets[1:] + offsets[:-1]) / 2
    weight = rise.sum(axis=-1)
    where = (rise * middle).sum(axis=-1) / np.maximum(weight, 1e-9)  # cells along the normal
    edge = base + normal[:, :, None, :] * (where * cell[:, None, None])[..., None]
    side_weight = weight.sum(axis=-1)  # (N, 4)
    seen = side_weight >= WEAK_SIDE * side_weight.max(axis=1, keepdims=True)
    centre, direction = _fit_lines(edge, weight)
    centre = np.where(seen[..., None], centre, (start + end) / 2)
    direction = np.where(seen[..., None], direction, along)
    corners = _meet(np.roll(centre, 1, axis=1), np.roll(direction, 1, axis=1), centre, direction)
    moved = np.linalg.norm(corners - detected, axis=-1) > MAX_SHIFT_CELLS * cell[:, None]
    return np.where((moved | ~np.isfinite(corners).all(-1))[..., None], detected, corners)


def _outward_sign(quads: np.ndarray) -> np.ndarray:
    """+1 for quads wound clockwise on screen (TL, TR, BR, BL), -1 for mirrored ones; (N, 1, 1)."""
    x, y = quads[..., 0], quads[..., 1]
    area = (x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y).sum(axis=1)
    return np.where(area >= 0, 1.0, -1.0)[:, None, None]


def _sample(image: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Bilinear grey levels (float32) at points (..., 2) of a uint8 image, clamped to it."""
    h, w = image.shape
    x = np.clip(points[..., 0], 0, w - 1.001).astype(np.float32)
    y = np.clip(points[..., 1], 0, h - 1.001).astype(np.float32)
    x0, y0 = x.astype(np.intp), y.astype(np.intp)
    fx, fy = x - x0, y - y0
    top = image[y0, x0] * (1 - fx) + image[y0, x0 + 1] * fx
    bottom = image[y0 + 1, x0] * (1 - fx) + image[y0 + 1, x0 + 1] * fx
    return top * (1 - fy) + bottom * fy


def _fit_lines(points: np.ndarray, weight: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted total-least-squares lines through points (N, 4, S, 2): centres and unit
    directions (N, 4, 2)."""
    w = weight / np.maximum(weight.sum(axis=-1, keepdims=True), 1e-9)
    centre = (w[..., None] * points).sum(axis=-2)
    d = points - centre[..., None, :]
    cxx = (w * d[..., 0] ** 2).sum(-1)
    cyy = (w * d[..., 1] ** 2).sum(-1)
    cxy = (w * d[..., 0] * d[..., 1]).sum(-1)
    angle = 0.5 * np.arctan2(2 * cxy, cxx - cyy)
    return centre, np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def _meet(p1: np.ndarray, d1: np.ndarray, p2: np.ndarray, d2: np.ndarray) -> np.ndarray:
    """Where lines p1 + t d1 and p2 + s d2 cross (..., 2); NaN for parallel lines."""
    cross = d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0]
    gap = p2 - p1
    t = (gap[..., 0] * d2[..., 1] - gap[..., 1] * d2[..., 0]) / np.where(
        np.abs(cross) < 1e-9, np.nan, cross
    )
    return p1 + t[..., None] * d1

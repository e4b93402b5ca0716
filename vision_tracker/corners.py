"""Sub-pixel tag corners from the tag's four edges: lines fitted to the dark-to-light edge.

A blurred corner is rounded, so methods that look at the corner itself (cornerSubPix, the
contour) pull it inwards; a straight edge's midpoint between dark and light does not move
under a symmetric blur (defocus, motion along the travel). So each side of a tag's black
square is sampled across at several points along it, the edge is placed at the centroid
of the rising intensity there, a line is fitted through those places, and each corner is
where two neighbouring lines meet. A side whose edge is not seen (a neighbour's body over
it, a highlight) keeps its line from the detector's corners.

The fit is one compiled loop over tags (numba, cached on disk): the numpy form of the same
arithmetic spent most of a tracked frame in small-array overhead.

Pixels: centres at whole coordinates; quads (N, 4, 2) in the tag's order TL, TR, BR, BL.
"""

from __future__ import annotations

import math

import numba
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
    quads = np.ascontiguousarray(np.asarray(quads_px, dtype=np.float64).reshape(-1, 4, 2))
    if len(quads) == 0:
        return quads.copy()
    image = np.ascontiguousarray(gray, dtype=np.uint8)
    refined = quads.copy()
    _refine_all(image, quads, float(cells), ALONG, OFFSETS, refined)
    return refined


OFFSETS = np.linspace(-ACROSS_CELLS, ACROSS_CELLS, ACROSS_STEPS)  # across the edge, in cells


@numba.njit(cache=True, error_model="numpy")
def _refine_all(image, quads, cells, along_at, offsets, out):
    """Every tag's passes (``out`` starts as the detected corners): each pass samples across
    the sides of the last corners, fits their lines and meets them; a tag stops once its
    corners move less than SETTLED_PX."""
    previous = np.empty((4, 2))
    for t in range(quads.shape[0]):
        for _ in range(PASSES):
            previous[:] = out[t]
            _one_pass(image, previous, quads[t], cells, along_at, offsets, out[t])
            if np.abs(out[t] - previous).max() < SETTLED_PX:
                break


@numba.njit(cache=True, error_model="numpy")
def _one_pass(image, quad, detected, cells, along_at, offsets, out):
    """One refinement of one tag: sample across its four sides, fit lines, meet them."""
    steps, samples = offsets.size, along_at.size
    side = np.empty((4, 2))
    length = np.empty(4)
    for s in range(4):
        side[s] = quad[(s + 1) % 4] - quad[s]
        length[s] = math.hypot(side[s, 0], side[s, 1])
    area = 0.0
    for s in range(4):
        area += quad[s, 0] * quad[(s + 1) % 4, 1] - quad[(s + 1) % 4, 0] * quad[s, 1]
    sign = 1.0 if area >= 0 else -1.0  # clockwise on screen (TL, TR, BR, BL), or mirrored
    cell = length.mean() / cells
    centre = np.empty((4, 2))
    direction = np.empty((4, 2))
    edge = np.empty((samples, 2))
    weight = np.empty(samples)
    profile = np.empty(steps)
    side_weight = np.zeros(4)
    for s in range(4):
        ax = side[s, 0] / max(length[s], 1e-9)
        ay = side[s, 1] / max(length[s], 1e-9)
        nx, ny = ay * sign * cell, -ax * sign * cell  # one cell outwards
        for j in range(samples):
            bx = quad[s, 0] + along_at[j] * side[s, 0]
            by = quad[s, 1] + along_at[j] * side[s, 1]
            for k in range(steps):
                profile[k] = _bilinear(image, bx + offsets[k] * nx, by + offsets[k] * ny)
            total = moment = 0.0
            for k in range(steps - 1):
                rise = max(profile[k + 1] - profile[k], 0.0)  # dark inside -> light outside
                total += rise
                moment += rise * (offsets[k] + offsets[k + 1]) / 2
            where = moment / max(total, 1e-9)  # cells along the normal
            edge[j, 0], edge[j, 1] = bx + nx * where, by + ny * where
            weight[j] = total
            side_weight[s] += total
        _fit_line(edge, weight, centre[s], direction[s])
    strongest = side_weight.max()
    for s in range(4):
        if side_weight[s] < WEAK_SIDE * strongest:  # not seen: the detector's line
            centre[s, 0] = quad[s, 0] + side[s, 0] / 2
            centre[s, 1] = quad[s, 1] + side[s, 1] / 2
            direction[s, 0] = side[s, 0] / max(length[s], 1e-9)
            direction[s, 1] = side[s, 1] / max(length[s], 1e-9)
    for s in range(4):
        p = (s + 3) % 4  # the side before corner s
        cross = direction[p, 0] * direction[s, 1] - direction[p, 1] * direction[s, 0]
        gx, gy = centre[s, 0] - centre[p, 0], centre[s, 1] - centre[p, 1]
        t = (gx * direction[s, 1] - gy * direction[s, 0]) / cross if abs(cross) >= 1e-9 else np.nan
        x, y = centre[p, 0] + t * direction[p, 0], centre[p, 1] + t * direction[p, 1]
        far = math.hypot(x - detected[s, 0], y - detected[s, 1]) > MAX_SHIFT_CELLS * cell
        if far or not (np.isfinite(x) and np.isfinite(y)):
            x, y = detected[s, 0], detected[s, 1]
        out[s, 0], out[s, 1] = x, y


@numba.njit(cache=True, error_model="numpy", inline="always")
def _bilinear(image, x, y):
    """The bilinear grey level at (x, y) px of a uint8 image, clamped to it."""
    h, w = image.shape
    x = min(max(x, 0.0), w - 1.001)
    y = min(max(y, 0.0), h - 1.001)
    x0, y0 = int(x), int(y)
    fx, fy = x - x0, y - y0
    top = image[y0, x0] * (1 - fx) + image[y0, x0 + 1] * fx
    bottom = image[y0 + 1, x0] * (1 - fx) + image[y0 + 1, x0 + 1] * fx
    return top * (1 - fy) + bottom * fy


@numba.njit(cache=True, error_model="numpy", inline="always")
def _fit_line(points, weight, centre, direction):
    """The weighted total-least-squares line through points (S, 2): its centre and unit
    direction, written into ``centre`` and ``direction`` (2,)."""
    total = max(weight.sum(), 1e-9)
    cx = cy = 0.0
    for j in range(points.shape[0]):
        cx += weight[j] / total * points[j, 0]
        cy += weight[j] / total * points[j, 1]
    cxx = cyy = cxy = 0.0
    for j in range(points.shape[0]):
        w = weight[j] / total
        dx, dy = points[j, 0] - cx, points[j, 1] - cy
        cxx += w * dx * dx
        cyy += w * dy * dy
        cxy += w * dx * dy
    angle = 0.5 * math.atan2(2 * cxy, cxx - cyy)
    centre[0], centre[1] = cx, cy
    direction[0], direction[1] = math.cos(angle), math.sin(angle)

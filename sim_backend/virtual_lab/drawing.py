"""Drawing on the virtual camera's float32 canvas: polygons, anti-aliased quads, warped textures.

Pixel centres sit at integer coordinates. Every primitive touches only the bounding box of
what it draws, so a robot costs its own patch of the frame, not the whole frame.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

SUPERSAMPLE = 4  # sub-pixel rendering factor for texture edges
SHIFT = 4  # fixed-point bits of sub-pixel polygon vertices
AFFINE_TOLERANCE_PX = 1e-3  # a warp this close to affine at the quad's corners is drawn affine


def fixed(points_px: np.ndarray) -> np.ndarray:
    """Pixel coordinates as the fixed-point int32 (``SHIFT`` bits) that cv2 polygon drawing takes."""
    return np.round(points_px * (1 << SHIFT)).astype(np.int32)


def fill_polygons(canvas: np.ndarray, polygons_px: np.ndarray, value: float) -> None:
    """Fill polygons (N, vertices, 2) with a grey level; cv2 draws float canvases without smoothing."""
    cv2.fillPoly(canvas, list(fixed(polygons_px)), float(value), cv2.LINE_AA, SHIFT)


def polygon_boxes(points_px: np.ndarray, shape: tuple[int, int], margin: int) -> np.ndarray:
    """Pixel boxes (N, 4) x0, y0, x1, y1 around point sets (N, points, 2), widened, clipped.

    x1 and y1 are exclusive; ``shape`` is the canvas's (height, width). A box wholly off
    the canvas comes out empty (x0 >= x1 or y0 >= y1).
    """
    h, w = shape
    lo = np.floor(points_px.min(axis=1)).astype(np.int64) - margin
    hi = np.ceil(points_px.max(axis=1)).astype(np.int64) + margin + 1
    return np.clip(np.column_stack([lo, hi]), 0, [w, h, w, h])


def fill_quad(canvas: np.ndarray, quad_px: np.ndarray, box, value: float) -> None:
    """Fill a convex quad (4, 2) within its box (``polygon_boxes``, margin 1) with a grey level.

    Edge pixels are blended by their coverage: a plain texture of about one texel per
    pixel, warped onto the quad, ramps from 1 to 0 across one pixel centred on each edge
    (cv2 smooths polygons only on 8-bit images, and half a pixel too wide).
    """
    x0, y0, x1, y1 = box
    if x0 >= x1 or y0 >= y1:
        return
    side = np.hypot(*(quad_px[[1, 2, 3, 0]] - quad_px).T).max()
    texels = max(int(round(side)), 2)
    cover = warp_texture(_plain(texels), quad_px - [x0, y0], (x1 - x0, y1 - y0))
    region = canvas[y0:y1, x0:x1]
    region += (np.float32(value) - region) * cover


@functools.cache
def _plain(texels: int) -> np.ndarray:
    """A square texture of ones (float32), ``texels`` a side."""
    return np.ones((texels, texels), np.float32)


def add_texture(canvas: np.ndarray, delta: np.ndarray, quad_px: np.ndarray, box) -> None:
    """Add a texture's difference from the surface under it (float32, 0 = no change) at a quad.

    The quad's corners TL, TR, BR, BL take the texture's outer corners; ``box`` is the quad's
    (``polygon_boxes``, margin 1). The texture is warped ``SUPERSAMPLE`` times finer and
    averaged down, so its edges land exactly where the projection puts them; outside the
    texture nothing changes.
    """
    x0, y0, x1, y1 = box
    if x0 >= x1 or y0 >= y1:
        return
    s = SUPERSAMPLE
    fine = warp_texture(delta, (quad_px - [x0, y0] + 0.5) * s - 0.5, ((x1 - x0) * s, (y1 - y0) * s))
    canvas[y0:y1, x0:x1] += cv2.resize(fine, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)


def warp_texture(texture: np.ndarray, quad_px: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """A texture warped (bilinear, 0 outside) so its outer corners land on a quad TL, TR, BR, BL.

    An image of ``size`` (width, height) px. Tags lie parallel to a nadir camera's sensor,
    so their warp is affine; it is drawn as one (about twice as fast) when it is affine
    to AFFINE_TOLERANCE_PX at the quad's corners.
    """
    th, tw = texture.shape
    source = np.array([[0, 0], [tw, 0], [tw, th], [0, th]], np.float32) - 0.5
    target = np.asarray(quad_px, np.float32)
    affine = cv2.getAffineTransform(source[:3], target[:3])
    if np.abs(affine @ [source[3, 0], source[3, 1], 1.0] - target[3]).max() < AFFINE_TOLERANCE_PX:
        return cv2.warpAffine(texture, affine, size, flags=cv2.INTER_LINEAR)
    warp = cv2.getPerspectiveTransform(source, target)
    return cv2.warpPerspective(texture, warp, size, flags=cv2.INTER_LINEAR)


def paste_picture(
    canvas: np.ndarray, picture: np.ndarray, quad_px: np.ndarray, base: float = 255.0
) -> None:
    """Paste a grey picture at a quad: its ``base`` level as a smooth quad, then the rest."""
    box = polygon_boxes(quad_px[None], canvas.shape, 1)[0]
    fill_quad(canvas, quad_px, box, base)
    add_texture(canvas, np.asarray(picture, np.float32) - np.float32(base), quad_px, box)


def tag_square(centre_xy: np.ndarray, theta: np.ndarray, side_mm) -> np.ndarray:
    """Corners (N, 4, 2) of tags in their own order TL, TR, BR, BL; a tag's +x points along theta.

    ``side_mm`` is one side for every tag or one per tag (N,).
    """
    half = np.broadcast_to(np.asarray(side_mm, np.float64) / 2, (len(centre_xy),))[:, None]
    lx, ly = np.array([-1.0, 1.0, 1.0, -1.0]) * half, np.array([1.0, 1.0, -1.0, -1.0]) * half
    cos, sin = np.cos(theta)[:, None], np.sin(theta)[:, None]
    x = centre_xy[:, 0:1] + cos * lx - sin * ly
    y = centre_xy[:, 1:2] + sin * lx + cos * ly
    return np.stack([x, y], axis=-1)


def polygon_edges(half: np.ndarray, per_edge: int) -> np.ndarray:
    """A rectangle's outline (mm) with points along each edge, so a lens can bend it."""
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]]) * half
    t = np.linspace(0, 1, per_edge, endpoint=False)[:, None]
    steps = (corners[1:] - corners[:-1])[:, None, :]
    return (corners[:-1, None, :] + t[None] * steps).reshape(-1, 2)

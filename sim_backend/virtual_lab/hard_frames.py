"""Hard frames for tag detectors: the virtual camera's scenes with real footage's flaws, and truth.

Each case names one flaw of overhead footage, or all of them at once: tags of 12 to 25 px a
side, motion blur along each robot's direction of travel, a specular highlight over part of
a tag, strong light gradients with vignetting, JPEG compression at quality 50 to 90, a
neighbouring body (a dark disc) over a tag's edge, slight defocus and 8-bit sensor noise.
``standard`` is the clean whole-arena view the tracker's benchmark uses. Frames are
1920 x 1080 with 30 robots by default and deterministic for (case, seed, frame index); each
comes with the true corners (px) of every tag in it, robots' and the arena's corner tags.

    frames = hard_frames("motion_blur", frames=3, seed=0)
    frames[0].image, frames[0].ids, frames[0].corners_px   # uint8, (N,), (N, 4, 2)
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict

from sim_backend.errors import SimError
from sim_backend.virtual_lab.camera import CameraModel, RobotPoses, VirtualCamera
from sim_backend.virtual_lab.camera_sensor import Imaging
from sim_backend.virtual_lab.drawing import fill_polygons, polygon_edges

CELLS_36H11 = 8  # cells across a 36h11 tag's black square (6 data + the border)
STANDARD_TAG_MM = 20.0


class HardCase(BaseModel):
    """One set of flaws; every robot of a frame gets each flaw switched on, its strength drawn
    per robot (or per frame for JPEG) from the ranges given."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    tag_side_px: tuple[float, float] | None = None  # None: 20 mm tags (about 24 px)
    motion_blur_px: tuple[float, float] | None = None  # smear length along the heading
    highlight_gain: tuple[float, float] | None = None  # peak grey levels added
    cover_cells: tuple[float, float] | None = None  # how far a neighbour's body reaches in
    jpeg_quality: tuple[int, int] | None = None
    imaging: Imaging = Imaging()


LIGHT = Imaging(vignetting=0.6, light_gradient=0.5, exposure=1.05)
CASES: dict[str, HardCase] = {
    "standard": HardCase(),
    "small_tags": HardCase(tag_side_px=(12.0, 25.0)),
    "motion_blur": HardCase(motion_blur_px=(1.5, 4.0)),
    "highlight": HardCase(highlight_gain=(150.0, 300.0)),
    "light": HardCase(imaging=LIGHT),
    "jpeg": HardCase(jpeg_quality=(50, 90)),
    "occluded_edge": HardCase(cover_cells=(0.5, 1.3)),
    "defocus": HardCase(imaging=Imaging(blur_sigma_px=1.0)),
    "noise": HardCase(imaging=Imaging(noise_sigma=6.0)),
    # every flaw at once, each at the mild end of its range (at full strength together no
    # detector reads a single tag)
    "all": HardCase(
        tag_side_px=(16.0, 25.0),
        motion_blur_px=(1.0, 2.5),
        highlight_gain=(100.0, 200.0),
        cover_cells=(0.3, 0.8),
        jpeg_quality=(70, 90),
        imaging=Imaging(vignetting=0.4, light_gradient=0.3, blur_sigma_px=0.7, noise_sigma=4.0),
    ),
}


class HardCaseError(SimError):
    """An unknown hard-frame case was asked for."""


@dataclass(frozen=True)
class HardFrame:
    """One hard frame: the image (H x W uint8), every tag's id (N,) and true corners (N, 4, 2)
    px in the tag's own order TL, TR, BR, BL, which of them are robots' (N,) bool, the state."""

    case: str
    index: int
    image: np.ndarray
    ids: np.ndarray
    corners_px: np.ndarray
    robot: np.ndarray
    state: RobotPoses
    jpeg_quality: int | None

    def score(self, ids: np.ndarray, corners_px: np.ndarray) -> FrameScore:
        """How detections (ids (N,), corners (N, 4, 2) px) match this frame's truth: a
        detection is right when a tag of its id lies within half a side of it."""
        ids = np.asarray(ids, np.int64).reshape(-1)
        corners = np.asarray(corners_px, np.float64).reshape(-1, 4, 2)
        truth_row = np.full(len(ids), -1)
        rows = {int(tag): row for row, tag in enumerate(self.ids)}
        for k, tag in enumerate(ids.tolist()):
            truth_row[k] = rows.get(tag, -1)
        known = truth_row >= 0
        truth = self.corners_px[np.where(known, truth_row, 0)]
        side = np.linalg.norm(truth - np.roll(truth, 1, axis=1), axis=-1).mean(axis=1)
        offset = np.linalg.norm(corners.mean(axis=1) - truth.mean(axis=1), axis=-1)
        right = known & (offset < side / 2)
        robot = right & self.robot[np.where(known, truth_row, 0)]
        found = np.unique(truth_row[robot])
        squared = ((corners[robot] - truth[robot]) ** 2).sum(axis=-1).ravel()
        return FrameScore(len(found), int(self.robot.sum()), int((~right).sum()), squared)


@dataclass(frozen=True)
class FrameScore:
    """Robot tags found (once each) of those in the frame, detections with a wrong id or
    place, and the squared corner errors (px^2) of the robot tags found."""

    found: int
    tags: int
    wrong_ids: int
    corner_sq_errors: np.ndarray


def case_named(name: str) -> HardCase:
    """The case called ``name``; the error lists the cases."""
    if name not in CASES:
        raise HardCaseError(f"unknown hard-frame case {name!r}; one of {', '.join(CASES)}")
    return CASES[name]


def hard_frames(
    case: str,
    *,
    frames: int = 3,
    robots: int = 30,
    seed: int = 0,
    camera: CameraModel | None = None,
) -> list[HardFrame]:
    """``frames`` frames of ``case`` with ``robots`` robots, deterministic for the seed."""
    spec = case_named(case)
    cam = VirtualCamera(camera or CameraModel(), imaging=spec.imaging, seed=seed)
    px_per_mm = _tag_px_per_mm(cam)
    return [
        _frame(case, spec, cam, px_per_mm, robots, np.random.default_rng([seed, k, robots]), k)
        for k in range(frames)
    ]


def _tag_px_per_mm(camera: VirtualCamera) -> float:
    """Pixels per mm at the robots' tag height under the middle of the camera."""
    height = camera.camera.height_mm - camera.scene.tag_height_mm
    return float(camera.camera_matrix[0, 0] / height)


def _frame(case, spec: HardCase, camera: VirtualCamera, px_per_mm: float, robots: int, rng, k):
    """Draw one frame: the scene, its flaws on the ideal canvas, the sensor, then JPEG."""
    state = _placement(spec, camera, px_per_mm, robots, rng)
    canvas = camera.render_ideal(state)
    quads = camera.tag_corners_px(state, ideal=True)
    body_px = camera.scene.robot_diameter_mm / 2 * px_per_mm  # a body's radius
    level = camera.scene.body_level
    if spec.highlight_gain is not None:
        _add_highlights(canvas, quads, rng.uniform(*spec.highlight_gain, robots), rng)
    if spec.motion_blur_px is not None:
        _smear(canvas, quads, rng.uniform(*spec.motion_blur_px, robots), body_px)
    if spec.cover_cells is not None:
        _cover_edges(canvas, quads, rng.uniform(*spec.cover_cells, robots), body_px, rng, level)
    image = camera.expose(canvas, k)
    quality = None
    if spec.jpeg_quality is not None:
        quality = int(rng.integers(spec.jpeg_quality[0], spec.jpeg_quality[1] + 1))
        image = _jpeg(image, quality)
    corner_ids, corner_quads = camera.corner_tags_px()
    ids = np.concatenate([state.tag_ids, corner_ids]).astype(np.int64)
    corners = np.concatenate([camera.tag_corners_px(state), corner_quads])
    robot = np.arange(len(ids)) < robots
    return HardFrame(case, k, image, ids, corners, robot, state, quality)


def _placement(spec: HardCase, camera: VirtualCamera, px_per_mm: float, robots: int, rng):
    """Robots on a jittered grid over the arena (clear of the corner tags), random headings."""
    if robots > 100:
        raise HardCaseError(f"a hard frame holds at most 100 robots, not {robots}")
    half_w = camera.scene.width_mm / 2 - 116.0
    half_h = camera.scene.height_mm / 2 - 124.0
    gx, gy = np.meshgrid(np.linspace(-half_w, half_w, 10), np.linspace(-half_h, half_h, 10))
    cells = np.column_stack([gx.ravel(), gy.ravel()])[rng.permutation(100)[:robots]]
    pos = cells + rng.uniform(-12, 12, (robots, 2))
    theta = rng.uniform(-np.pi, np.pi, robots)
    sides = None
    if spec.tag_side_px is not None:
        sides = rng.uniform(*spec.tag_side_px, robots) / px_per_mm
    else:
        sides = np.full(robots, STANDARD_TAG_MM)
    ids = rng.permutation(500)[:robots]
    return RobotPoses(pos[:, 0], pos[:, 1], theta, ids, sides)


def _boxes(quads: np.ndarray, grow: np.ndarray, shape) -> np.ndarray:
    """Integer boxes (N, 4) x0, y0, x1, y1 around quads (N, 4, 2), widened by ``grow`` (N,) px."""
    h, w = shape
    lo = np.floor(quads.min(axis=1) - grow[:, None]).astype(np.int64)
    hi = np.ceil(quads.max(axis=1) + grow[:, None]).astype(np.int64) + 1
    return np.clip(np.column_stack([lo, hi]), 0, [w, h, w, h])


def _add_highlights(canvas: np.ndarray, quads: np.ndarray, gains: np.ndarray, rng) -> None:
    """A bright glare spot (Gaussian, sd an eighth to a fifth of the side) over part of each tag."""
    sides = np.linalg.norm(quads[:, 1] - quads[:, 0], axis=1)
    centres = quads.mean(axis=1) + rng.uniform(-0.3, 0.3, (len(quads), 2)) * sides[:, None]
    sigmas = rng.uniform(0.12, 0.22, len(quads)) * sides
    boxes = _boxes(centres[:, None, :], 3 * sigmas, canvas.shape)
    for (x0, y0, x1, y1), (cx, cy), sigma, gain in zip(boxes, centres, sigmas, gains, strict=True):
        ys, xs = np.mgrid[y0:y1, x0:x1]
        spot = np.exp(-((xs - cx) ** 2 + (ys - cy) ** 2) / (2 * sigma**2))
        canvas[y0:y1, x0:x1] += (gain * spot).astype(np.float32)


def _smear(canvas, quads, lengths: np.ndarray, body_px: float) -> None:
    """Blur each robot's patch along its heading (its tag's +x) by ``lengths`` px: its motion
    during one exposure, over the still floor; ``body_px`` is a body's radius in px."""
    axis = (quads[:, 1] + quads[:, 2] - quads[:, 0] - quads[:, 3]) / 2
    angles = np.arctan2(axis[:, 1], axis[:, 0])
    reach = body_px - np.linalg.norm(quads[:, 0] - quads.mean(axis=1), axis=1) + lengths + 2
    boxes = _boxes(quads, reach, canvas.shape)
    for (x0, y0, x1, y1), angle, length in zip(boxes, angles, lengths, strict=True):
        patch = canvas[y0:y1, x0:x1]
        patch[...] = cv2.filter2D(
            patch, -1, _line_kernel(length, angle), borderType=cv2.BORDER_REPLICATE
        )


def _line_kernel(length: float, angle: float) -> np.ndarray:
    """A normalised kernel: a straight smear of ``length`` px at ``angle`` rad, anti-aliased."""
    half = int(np.ceil(length / 2)) + 1
    kernel = np.zeros((2 * half + 1, 2 * half + 1), np.float32)
    steps = np.linspace(-length / 2, length / 2, max(int(length * 8), 2))
    x, y = half + steps * np.cos(angle), half + steps * np.sin(angle)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    for dx, dy, weight in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)),
                           (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):  # fmt: skip
        np.add.at(kernel, (y0 + dy, x0 + dx), weight)
    return kernel / kernel.sum()


def _cover_edges(canvas, quads, depths_cells: np.ndarray, radius: float, rng, level) -> None:
    """A neighbour's dark body (radius px, grey ``level``) over one edge of each tag, reaching
    ``depths_cells`` cells in from the outer edge of the tag's white margin."""
    sides = np.linalg.norm(quads[:, 1] - quads[:, 0], axis=1)
    cell = sides / CELLS_36H11
    edge = rng.integers(0, 4, len(quads))
    mids = (quads + np.roll(quads, -1, axis=1)) / 2
    centre = quads.mean(axis=1)
    mid = mids[np.arange(len(quads)), edge]
    outward = (mid - centre) / np.linalg.norm(mid - centre, axis=1, keepdims=True)
    reach = sides / 2 + cell - depths_cells * cell  # distance from tag centre to the disc's rim
    discs = centre + outward * (reach + radius)[:, None]
    rim = polygon_edges(np.array([1.0, 1.0]), 16)
    rim = rim / np.linalg.norm(rim, axis=1, keepdims=True)
    fill_polygons(canvas, discs[:, None, :] + rim[None] * radius, level)


def _jpeg(image: np.ndarray, quality: int) -> np.ndarray:
    """The image after a round trip through JPEG at ``quality`` (0-100)."""
    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise HardCaseError("OpenCV could not encode a JPEG")
    return cv2.imdecode(data, cv2.IMREAD_GRAYSCALE)


__all__ = ["CASES", "FrameScore", "HardCase", "HardFrame", "case_named", "hard_frames"]

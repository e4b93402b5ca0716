"""Arena calibration: pixels -> arena millimetres from corner tags, with lens and parallax corrections.

Corner tags lie flat on the floor at known arena positions, axis-aligned with the arena (a
tag's +x along arena +x). Their 4 corners each give point pairs for a RANSAC homography from
undistorted pixels to floor millimetres. A robot's tag sits ``tag_height_mm`` above the
floor; seen from the camera centre C it lands on the floor farther out, so its true position
is C + (floor point - C) * (C_z - h) / C_z. C comes from solvePnP on the corner tags, with
the intrinsics if given, else with a focal length fitted to a given camera height.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from ohc_protocol.files import describe_problems, load_json_file, load_toml_file, validate_file
from vision_tracker.errors import ArenaCalibrationError
from vision_tracker.layout import CORNER_TAG_SIZE_MM, corner_tag_centres
from vision_tracker.tag_detector import Detections

# A homography this ill-conditioned maps pixels to nonsense (and cannot be inverted).
MAX_HOMOGRAPHY_CONDITION = 1e12
DISTORTION_LENGTHS = (4, 5, 8, 12, 14)  # the coefficient counts OpenCV's lens models take


class ArenaLayout(BaseModel):
    """Where the corner tags are: id -> centre (x_mm, y_mm), all of one side length (mm)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    corner_tags: dict[int, tuple[float, float]] = Field(default_factory=corner_tag_centres)
    corner_tag_size_mm: float = Field(CORNER_TAG_SIZE_MM, gt=0)

    @model_validator(mode="after")
    def _enough_tags(self) -> ArenaLayout:
        if len(self.corner_tags) < 4:
            raise ValueError(f"an arena needs at least 4 corner tags, got {len(self.corner_tags)}")
        return self

    def tag_corners_mm(self, tag_ids: np.ndarray) -> np.ndarray:
        """Arena positions (N, 4, 2) of the corners TL, TR, BR, BL of the given corner tags."""
        half = self.corner_tag_size_mm / 2
        local = np.array([[-half, half], [half, half], [half, -half], [-half, -half]])
        centres = np.array([self.corner_tags[int(i)] for i in tag_ids], dtype=np.float64)
        return centres.reshape(-1, 1, 2) + local


class Intrinsics(BaseModel):
    """A camera's matrix K (3 x 3, px), distortion coefficients and the image size it holds for."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    camera_matrix: tuple[
        tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]
    ]
    dist_coeffs: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    image_size: tuple[int, int]
    rms_px: float | None = Field(None, ge=0)

    @field_validator("camera_matrix")
    @classmethod
    def _pinhole(cls, k: tuple[tuple[float, ...], ...]) -> tuple[tuple[float, ...], ...]:
        if not (k[0][0] > 0 and k[1][1] > 0):
            raise ValueError(
                f"the focal lengths k[0][0], k[1][1] must be > 0, got {k[0][0]}, {k[1][1]}"
            )
        if k[1][0] != 0 or tuple(k[2]) != (0.0, 0.0, 1.0):
            raise ValueError("a camera matrix has the rows [fx, s, cx], [0, fy, cy], [0, 0, 1]")
        return k

    @field_validator("dist_coeffs")
    @classmethod
    def _lens_model(cls, d: tuple[float, ...]) -> tuple[float, ...]:
        if len(d) not in DISTORTION_LENGTHS:
            raise ValueError(f"takes 4, 5, 8, 12 or 14 coefficients, got {len(d)}")
        return d

    @field_validator("image_size")
    @classmethod
    def _positive_size(cls, size: tuple[int, int]) -> tuple[int, int]:
        return _check_image_size(size)

    @property
    def k(self) -> np.ndarray:
        return np.array(self.camera_matrix, dtype=np.float64)

    @property
    def d(self) -> np.ndarray:
        return np.array(self.dist_coeffs, dtype=np.float64)


class CameraHeights(BaseModel):
    """Heights above the floor (mm): the robots' tags, and the camera if known (parallax)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    tag_height_mm: float = Field(0.0, ge=0)
    camera_height_mm: float | None = Field(None, gt=0)

    @field_validator("camera_height_mm")
    @classmethod
    def _above_the_tags(cls, height: float | None, info: ValidationInfo) -> float | None:
        tags = info.data.get("tag_height_mm")
        if height is not None and tags is not None and not height > tags:
            raise ValueError(
                f"the camera must be above the robots' tags ({tags:g} mm), got {height:g} mm"
            )
        return height


class ArenaCalibration(BaseModel):
    """Everything needed to turn tag pixels into arena millimetres, and how well it fits."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    version: int = 1
    image_size: tuple[int, int]
    homography: tuple[
        tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]
    ]
    intrinsics: Intrinsics | None = None
    camera_centre_mm: tuple[float, float, float] | None = None
    tag_height_mm: float = Field(0.0, ge=0)
    layout: ArenaLayout
    reprojection_error_mm: float = Field(ge=0)
    reprojection_error_px: float = Field(ge=0)
    corner_tags_used: tuple[int, ...]

    @field_validator("image_size")
    @classmethod
    def _positive_size(cls, size: tuple[int, int]) -> tuple[int, int]:
        return _check_image_size(size)

    @field_validator("homography")
    @classmethod
    def _invertible(cls, rows: tuple[tuple[float, ...], ...]) -> tuple[tuple[float, ...], ...]:
        condition = np.linalg.cond(np.array(rows, dtype=np.float64))
        if not condition < MAX_HOMOGRAPHY_CONDITION:
            raise ValueError("the matrix is singular: it cannot map pixels to the arena")
        return rows

    @model_validator(mode="after")
    def _parallax_needs_camera(self) -> ArenaCalibration:
        if self.camera_centre_mm is None:
            if self.tag_height_mm > 0:
                raise ValueError(
                    "tag_height_mm > 0 needs camera_centre_mm for the parallax correction"
                )
        elif not self.camera_centre_mm[2] > self.tag_height_mm:
            raise ValueError(
                f"camera_centre_mm: the camera ({self.camera_centre_mm[2]:g} mm up) must be "
                f"above the robots' tags (tag_height_mm {self.tag_height_mm:g})"
            )
        return self

    # ---- mapping ---------------------------------------------------------------------
    def undistort(self, points_px: np.ndarray) -> np.ndarray:
        """Pixel positions (..., 2) as an ideal pinhole camera would see them."""
        points = np.asarray(points_px, dtype=np.float64)
        if self.intrinsics is None or not np.any(self.intrinsics.d):
            return points
        k = self.intrinsics.k
        flat = cv2.undistortPoints(points.reshape(-1, 1, 2), k, self.intrinsics.d, P=k)
        return flat.reshape(points.shape)

    def to_floor(self, points_px: np.ndarray) -> np.ndarray:
        """Floor positions (..., 2) in mm of image points (..., 2) on the floor plane."""
        points = self.undistort(points_px)
        flat = points.reshape(-1, 1, 2).astype(np.float64)
        if len(flat) == 0:
            return points.copy()
        mapped = cv2.perspectiveTransform(flat, np.array(self.homography))
        return mapped.reshape(points.shape)

    def to_arena(self, points_px: np.ndarray, height_mm: float | None = None) -> np.ndarray:
        """Arena positions (..., 2) in mm of image points at a height above the floor (mm)."""
        floor = self.to_floor(points_px)
        height = self._height(height_mm)
        if height == 0:
            return floor
        cx, cy, cz = self.camera_centre_mm
        centre = np.array([cx, cy])
        return centre + (floor - centre) * ((cz - height) / cz)

    def to_pixels(self, points_mm: np.ndarray, height_mm: float | None = None) -> np.ndarray:
        """Ideal (undistorted) pixel positions (..., 2) of arena points at a height, for regions."""
        points = np.asarray(points_mm, dtype=np.float64)
        height = self._height(height_mm)
        if height:
            cx, cy, cz = self.camera_centre_mm
            centre = np.array([cx, cy])
            points = centre + (points - centre) * (cz / (cz - height))
        flat = points.reshape(-1, 1, 2)
        if len(flat) == 0:
            return points.copy()
        inverse = np.linalg.inv(np.array(self.homography))
        pixels = cv2.perspectiveTransform(flat, inverse).reshape(points.shape)
        if self.intrinsics is not None and np.any(self.intrinsics.d):
            return _distort(pixels, self.intrinsics)
        return pixels

    def _height(self, height_mm: float | None) -> float:
        """A height above the floor (mm) this calibration can correct: 0, or below the camera."""
        height = self.tag_height_mm if height_mm is None else float(height_mm)
        if height == 0:
            return 0.0
        if self.camera_centre_mm is None:
            raise ArenaCalibrationError(
                "this calibration has no camera centre, so it cannot correct for tag height"
            )
        if not 0 <= height < self.camera_centre_mm[2]:
            raise ArenaCalibrationError(
                f"a height of {height:g} mm is not between the floor and the camera "
                f"({self.camera_centre_mm[2]:g} mm up)"
            )
        return height

    def poses(self, corners_px: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tag centres x, y (mm) and headings (rad CCW from +x) from tag corners (N, 4, 2) px."""
        quad = self.to_arena(corners_px)
        centre = quad.mean(axis=1)
        axis = (quad[:, 1] + quad[:, 2]) - (quad[:, 0] + quad[:, 3])
        return centre[:, 0], centre[:, 1], np.arctan2(axis[:, 1], axis[:, 0])

    # ---- files -----------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write the calibration as JSON; returns the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self.model_dump_json(indent=2) + "\n")
        return path

    @classmethod
    def load(cls, path: str | Path) -> ArenaCalibration:
        """Read a calibration file; a missing, unreadable or malformed file is one clear error."""
        what, error = "calibration file", ArenaCalibrationError
        data = load_json_file(path, what=what, error=error)
        return validate_file(cls, data, path, what=what, error=error)


def _check_image_size(size: tuple[int, int]) -> tuple[int, int]:
    """An image size (width, height) in px, both at least 1."""
    if min(size) < 1:
        raise ValueError(f"width and height must be at least 1 px, got {size[0]}x{size[1]}")
    return size


def _distort(ideal_px: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """Distorted pixel positions of ideal ones, through the lens model."""
    k = intrinsics.k
    flat = ideal_px.reshape(-1, 2)
    normalised = (flat - k[:2, 2]) / np.diag(k)[:2]
    points = np.column_stack([normalised, np.ones(len(flat))])
    pixels, _ = cv2.projectPoints(points, np.zeros(3), np.zeros(3), k, intrinsics.d)
    return pixels.reshape(ideal_px.shape)


def _camera_centre(
    object_mm: np.ndarray, image_px: np.ndarray, k: np.ndarray, d: np.ndarray
) -> np.ndarray:
    """Camera centre (x, y, z) in arena mm from floor points (N, 2) and their pixels (N, 2)."""
    objects = np.column_stack([object_mm, np.zeros(len(object_mm))])
    ok, rvec, tvec = cv2.solvePnP(objects, image_px, k, d, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        raise ArenaCalibrationError("cannot find the camera pose from the corner tags")
    rotation, _ = cv2.Rodrigues(rvec)
    centre = -rotation.T @ tvec.reshape(3)
    if centre[2] <= 0:
        raise ArenaCalibrationError("the corner tags put the camera below the floor")
    return centre


def _centre_for_height(
    object_mm: np.ndarray, image_px: np.ndarray, image_size: tuple[int, int], height_mm: float
) -> np.ndarray:
    """Camera centre with a focal length fitted so the camera stands ``height_mm`` above the floor.

    The principal point is taken at the image centre and pixels square; solvePnP's camera
    height grows in proportion to the focal length, so a few fixed-point steps converge.
    """
    w, h = image_size
    focal = float(max(w, h))
    centre = np.zeros(3)
    for _ in range(8):
        k = np.array([[focal, 0, (w - 1) / 2], [0, focal, (h - 1) / 2], [0, 0, 1]])
        centre = _camera_centre(object_mm, image_px, k, np.zeros(5))
        if abs(centre[2] - height_mm) < 1e-3 * height_mm:
            break
        focal *= height_mm / centre[2]
    return centre


def calibrate_arena(
    detections: Detections,
    image_size: tuple[int, int],
    layout: ArenaLayout | None = None,
    intrinsics: Intrinsics | None = None,
    camera_height_mm: float | None = None,
    tag_height_mm: float = 0.0,
    ransac_threshold_mm: float = 3.0,
) -> ArenaCalibration:
    """The arena calibration from one frame's detections of the corner tags.

    ``image_size`` is (width, height) in px. Parallax correction (``tag_height_mm`` > 0)
    needs the intrinsics or the camera's height above the floor (above the tags).
    """
    try:
        CameraHeights(camera_height_mm=camera_height_mm, tag_height_mm=tag_height_mm)
    except ValidationError as error:
        raise ArenaCalibrationError(describe_problems(error)) from None
    layout = layout or ArenaLayout()
    wanted = np.array(sorted(layout.corner_tags), dtype=np.int64)
    seen = np.isin(detections.ids, wanted)
    ids, counts = np.unique(detections.ids[seen], return_counts=True)
    if np.any(counts > 1):
        raise ArenaCalibrationError(
            f"corner tag(s) {ids[counts > 1].tolist()} seen more than once in the frame"
        )
    missing = sorted(set(wanted.tolist()) - set(ids.tolist()))
    if len(ids) < 4:
        raise ArenaCalibrationError(
            f"only {len(ids)} of the corner tags are visible; missing ids {missing} "
            "(at least 4 are needed)"
        )
    image_px = detections.corners[seen].reshape(-1, 2)
    object_mm = layout.tag_corners_mm(detections.ids[seen]).reshape(-1, 2)
    ideal_px = image_px
    if intrinsics is not None:
        if tuple(intrinsics.image_size) != tuple(image_size):
            raise ArenaCalibrationError(
                f"the intrinsics are for {intrinsics.image_size[0]}x{intrinsics.image_size[1]} "
                f"images, the frame is {image_size[0]}x{image_size[1]}"
            )
        k = intrinsics.k
        ideal_px = cv2.undistortPoints(image_px.reshape(-1, 1, 2), k, intrinsics.d, P=k)
        ideal_px = ideal_px.reshape(-1, 2)
    homography, inliers = cv2.findHomography(
        ideal_px, object_mm, cv2.RANSAC, ransacReprojThreshold=ransac_threshold_mm
    )
    if homography is None:
        raise ArenaCalibrationError("the corner tags do not determine a homography")
    mapped = cv2.perspectiveTransform(ideal_px.reshape(-1, 1, 2), homography).reshape(-1, 2)
    back = cv2.perspectiveTransform(object_mm.reshape(-1, 1, 2), np.linalg.inv(homography)).reshape(
        -1, 2
    )
    error_mm = float(np.sqrt(np.mean(np.sum((mapped - object_mm) ** 2, axis=1))))
    error_px = float(np.sqrt(np.mean(np.sum((back - ideal_px) ** 2, axis=1))))
    centre = None
    if intrinsics is not None:
        centre = _camera_centre(object_mm, image_px, intrinsics.k, intrinsics.d)
    elif camera_height_mm is not None:
        centre = _centre_for_height(object_mm, image_px, image_size, camera_height_mm)
    if tag_height_mm > 0 and centre is None:
        raise ArenaCalibrationError(
            "a tag height above the floor needs --camera-height-mm or intrinsics "
            "to correct for parallax"
        )
    if centre is not None and not centre[2] > tag_height_mm:
        raise ArenaCalibrationError(
            f"the corner tags put the camera {centre[2]:.0f} mm up, not above the robots' "
            f"tags ({tag_height_mm:g} mm): check the intrinsics and the tag height"
        )
    return ArenaCalibration(
        image_size=(int(image_size[0]), int(image_size[1])),
        homography=tuple(tuple(float(v) for v in row) for row in homography / homography[2, 2]),
        intrinsics=intrinsics,
        camera_centre_mm=None if centre is None else tuple(float(v) for v in centre),
        tag_height_mm=float(tag_height_mm),
        layout=layout,
        reprojection_error_mm=error_mm,
        reprojection_error_px=error_px,
        corner_tags_used=tuple(int(i) for i in ids),
    )


def load_layout(path: str | Path) -> ArenaLayout:
    """Read an arena layout TOML (``corner_tag_size_mm``, ``[corner_tags]`` id = [x_mm, y_mm])."""
    what, error = "layout file", ArenaCalibrationError
    data = load_toml_file(path, what=what, error=error)
    return validate_file(ArenaLayout, data, path, what=what, error=error)


def load_intrinsics(path: str | Path) -> Intrinsics:
    """Read camera intrinsics saved as JSON (``camera_matrix``, ``dist_coeffs``, ``image_size``)."""
    what, error = "intrinsics file", ArenaCalibrationError
    data = load_json_file(path, what=what, error=error)
    return validate_file(Intrinsics, data, path, what=what, error=error)

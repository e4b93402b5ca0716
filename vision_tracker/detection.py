"""AprilTag detection with cv2.aruco: one detector, tuned for small tags, on whole frames or regions.

OpenCV 4.11 returns ids shaped (N, 1) and ``None`` when nothing is found; 5.x returns (N,)
and an empty array. ``normalise`` turns either into ids (N,) int64 and corners (N, 4, 2)
float64 (top-left, top-right, bottom-right, bottom-left of each tag's own frame), sorted by id.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Any, Literal

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from vision_tracker.errors import DetectorConfigError

FAMILIES = (
    "DICT_APRILTAG_16h5",
    "DICT_APRILTAG_25h9",
    "DICT_APRILTAG_36h10",
    "DICT_APRILTAG_36h11",
)
REFINEMENTS = {
    "none": cv2.aruco.CORNER_REFINE_NONE,
    "subpix": cv2.aruco.CORNER_REFINE_SUBPIX,
    "contour": cv2.aruco.CORNER_REFINE_CONTOUR,
    "apriltag": cv2.aruco.CORNER_REFINE_APRILTAG,
}


class DetectorConfig(BaseModel):
    """How tags are found: family, corner refinement, expected tag sizes (px), threshold windows."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    family: str = "DICT_APRILTAG_36h11"
    corner_refinement: Literal["none", "subpix", "contour", "apriltag"] = "contour"
    min_tag_side_px: float = Field(12.0, gt=2)
    max_tag_side_px: float = Field(300.0, gt=2)
    threshold_window_px: tuple[int, ...] = (5, 15)
    threshold_constant: float = 7.0
    subpix_window_px: int = Field(3, ge=1, le=10)
    # bit reading: cells resampled at 8 px, their outer 30 % ignored (blur bleeds across edges)
    pixels_per_cell: int = Field(8, ge=2, le=32)
    cell_margin: float = Field(0.3, ge=0, lt=0.5)
    error_correction_rate: float = Field(0.6, ge=0, le=1)
    polygon_accuracy_rate: float = Field(0.05, gt=0, lt=0.5)
    region_side_px: int = Field(64, ge=16)
    # regions are searched first with one window (fast), then missed ones with all windows
    region_threshold_window_px: tuple[int, ...] = (7,)

    @field_validator("family")
    @classmethod
    def _known_family(cls, value: str) -> str:
        if value not in FAMILIES:
            close = difflib.get_close_matches(value, FAMILIES, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else f"; one of {', '.join(FAMILIES)}"
            raise ValueError(f"unknown tag family {value!r}{hint}")
        return value

    @field_validator("threshold_window_px", "region_threshold_window_px")
    @classmethod
    def _odd_windows(cls, value: tuple[int, ...]) -> tuple[int, ...]:
        if not value or any(w < 3 or w % 2 == 0 for w in value):
            raise ValueError(f"threshold windows must be odd and at least 3 px, not {value}")
        return tuple(sorted(value))

    @model_validator(mode="after")
    def _sizes_in_order(self) -> DetectorConfig:
        if self.min_tag_side_px >= self.max_tag_side_px:
            raise ValueError(
                f"min_tag_side_px {self.min_tag_side_px} must be below max_tag_side_px "
                f"{self.max_tag_side_px}"
            )
        return self


@dataclass(frozen=True)
class Detections:
    """Tags found in one image: ids (N,) int64 and corners (N, 4, 2) float64 pixels, by id."""

    ids: np.ndarray
    corners: np.ndarray

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def centres(self) -> np.ndarray:
        """Centre (N, 2) of each tag in pixels (mean of its corners)."""
        return self.corners.mean(axis=1)

    @staticmethod
    def empty() -> Detections:
        """No tags."""
        return Detections(np.zeros(0, np.int64), np.zeros((0, 4, 2)))


def normalise(corners: Any, ids: Any) -> Detections:
    """Detections from what ``detectMarkers`` returned in OpenCV 4.11 or 5.x, sorted by id."""
    if ids is None or len(ids) == 0:
        return Detections.empty()
    flat_ids = np.asarray(ids, dtype=np.int64).reshape(-1)
    quads = np.asarray(corners, dtype=np.float64).reshape(len(flat_ids), 4, 2)
    order = np.argsort(flat_ids, kind="stable")
    return Detections(flat_ids[order], quads[order])


class TagDetector:
    """Finds tags in grey-scale images, in the whole frame or in square regions around points."""

    def __init__(self, config: DetectorConfig | None = None) -> None:
        self.config = config or DetectorConfig()
        self.dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.config.family))
        self._detectors: dict[tuple[int, int], cv2.aruco.ArucoDetector] = {}

    def _detector_for(
        self, shape: tuple[int, ...], windows: tuple[int, ...]
    ) -> cv2.aruco.ArucoDetector:
        """A detector whose size limits (given in px) match this image size."""
        key = (int(shape[0]), int(shape[1]), windows)
        if key not in self._detectors:
            if len(self._detectors) >= 64:  # mosaics come in many sizes; keep the cache small
                self._detectors.clear()
            self._detectors[key] = cv2.aruco.ArucoDetector(
                self.dictionary, self._parameters(max(key[:2]), windows)
            )
        return self._detectors[key]

    def _parameters(
        self, longest_side_px: int, windows: tuple[int, ...]
    ) -> cv2.aruco.DetectorParameters:
        """Detector parameters for small tags: few threshold windows, refined corners."""
        c = self.config
        p = cv2.aruco.DetectorParameters()
        p.adaptiveThreshWinSizeMin = windows[0]
        p.adaptiveThreshWinSizeMax = windows[-1]
        p.adaptiveThreshWinSizeStep = (
            max(windows[1] - windows[0], 1) if len(windows) > 1 else windows[0]
        )
        p.adaptiveThreshConstant = c.threshold_constant
        p.minMarkerPerimeterRate = 4 * c.min_tag_side_px / longest_side_px
        p.maxMarkerPerimeterRate = 4 * c.max_tag_side_px / longest_side_px
        p.cornerRefinementMethod = REFINEMENTS[c.corner_refinement]
        p.cornerRefinementWinSize = c.subpix_window_px
        p.cornerRefinementMinAccuracy = 0.01
        p.cornerRefinementMaxIterations = 50
        p.minDistanceToBorder = 1
        p.perspectiveRemovePixelPerCell = c.pixels_per_cell
        p.perspectiveRemoveIgnoredMarginPerCell = c.cell_margin
        p.errorCorrectionRate = c.error_correction_rate
        p.polygonalApproxAccuracyRate = c.polygon_accuracy_rate
        if c.corner_refinement == "apriltag":
            p.aprilTagQuadDecimate = 2.0
            p.aprilTagQuadSigma = 0.8
        return p

    def detect(self, gray: np.ndarray, windows: tuple[int, ...] | None = None) -> Detections:
        """Every tag of the family in a grey-scale image (H x W uint8).

        ``windows`` overrides the adaptive-threshold window sizes (px) of the configuration.
        """
        if gray.ndim != 2 or gray.dtype != np.uint8:
            raise DetectorConfigError(
                f"the detector needs a grey-scale uint8 image, not {gray.dtype} {gray.shape}"
            )
        windows = tuple(windows or self.config.threshold_window_px)
        corners, ids, _ = self._detector_for(gray.shape, windows).detectMarkers(gray)
        return normalise(corners, ids)

    def detect_near(
        self,
        gray: np.ndarray,
        points_px: np.ndarray,
        side_px: int | None = None,
        windows: tuple[int, ...] | None = None,
    ) -> Detections:
        """Tags within square regions (``side_px``, by default ``region_side_px``) centred on
        points (M, 2), in one pass.

        The regions are cut out with one fancy-indexing gather, tiled into a mosaic with
        white gutters, detected together, and mapped back to frame pixels.
        """
        points = np.asarray(points_px, dtype=np.float64).reshape(-1, 2)
        if len(points) == 0:
            return Detections.empty()
        side = int(side_px or self.config.region_side_px)
        patches, origin = _cut_regions(gray, points, side)
        mosaic, per_row = _tile(patches)
        found = self.detect(mosaic, windows)
        return _unique(_back_to_frame(found, origin, per_row, side))


GUTTER_PX = 8  # white space between the regions of a mosaic


def _cut_regions(gray: np.ndarray, points: np.ndarray, side: int):
    """Square patches (M, side, side) centred on points, kept inside the frame, and their origins."""
    h, w = gray.shape
    origin = np.round(points - side / 2).astype(np.int64)
    origin[:, 0] = np.clip(origin[:, 0], 0, max(w - side, 0))
    origin[:, 1] = np.clip(origin[:, 1], 0, max(h - side, 0))
    steps = np.arange(side)
    rows = np.clip(origin[:, 1, None] + steps, 0, h - 1)
    cols = np.clip(origin[:, 0, None] + steps, 0, w - 1)
    return gray[rows[:, :, None], cols[:, None, :]], origin


def _tile(patches: np.ndarray) -> tuple[np.ndarray, int]:
    """The patches laid out row by row on white, GUTTER_PX apart; returns it and tiles per row."""
    m, side, _ = patches.shape
    per_row = int(np.ceil(np.sqrt(m)))
    n_rows = int(np.ceil(m / per_row))
    cell = side + GUTTER_PX
    mosaic = np.full((n_rows * cell + GUTTER_PX, per_row * cell + GUTTER_PX), 255, np.uint8)
    tiles = mosaic[GUTTER_PX:, GUTTER_PX:].reshape(n_rows, cell, per_row, cell)
    padded = np.full((n_rows * per_row, side, side), 255, np.uint8)
    padded[:m] = patches
    tiles[:, :side, :, :side] = padded.reshape(n_rows, per_row, side, side).transpose(0, 2, 1, 3)
    return mosaic, per_row


def _back_to_frame(found: Detections, origin: np.ndarray, per_row: int, side: int) -> Detections:
    """Mosaic detections moved back to frame pixels, by the tile each tag's centre lies in."""
    if len(found) == 0:
        return found
    cell = side + GUTTER_PX
    centre = found.centres - GUTTER_PX
    tile_xy = np.floor(centre / cell).astype(np.int64)
    tile = tile_xy[:, 1] * per_row + tile_xy[:, 0]
    inside = (tile >= 0) & (tile < len(origin)) & (tile_xy[:, 0] < per_row)
    tile = np.where(inside, tile, 0)
    offset = origin[tile] - (tile_xy * cell + GUTTER_PX)
    corners = found.corners + offset[:, None, :]
    return Detections(found.ids[inside], corners[inside])


def merge(first: Detections, second: Detections) -> Detections:
    """One set of detections from two searches, sorted by id, repeats dropped."""
    ids = np.concatenate([first.ids, second.ids])
    corners = np.concatenate([first.corners, second.corners])
    order = np.argsort(ids, kind="stable")
    return _unique(Detections(ids[order], corners[order]))


def _unique(detections: Detections) -> Detections:
    """Drop repeats of one tag seen in two overlapping regions (same id, same place)."""
    if len(detections) < 2:
        return detections
    centres = detections.centres
    same_id = detections.ids[:, None] == detections.ids[None, :]
    close = np.linalg.norm(centres[:, None] - centres[None, :], axis=-1) < 2.0
    earlier = np.tril(same_id & close, k=-1).any(axis=1)
    keep = ~earlier
    return Detections(detections.ids[keep], detections.corners[keep])

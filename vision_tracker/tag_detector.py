"""Tag detection behind one type: cv2.aruco, AprilTag 3, or both (``auto``), whole frame or regions.

``TagDetector(config)`` finds tags with the detector ``config.detector`` names:

- ``aruco``: cv2.aruco, tuned for small tags; fast (a 1080p frame in about 30 ms here);
- ``apriltag3``: the AprilTag 3 library; finds more of the smallest and most blurred tags
  and corners more precisely, but takes about three times as long;
- ``auto``: aruco first, then AprilTag 3 only where an expected tag was not found: on the
  regions searched for it; in a whole-frame search, on the quads aruco could not read,
  then (unless told not to) on the whole frame.

Either way the corners are then refined (``corner_refinement``; ``edges``, the default,
fits lines to the tag's four edges, see ``vision_tracker.corners``). Results are
``Detections`` (``vision_tracker.detections``): ids (N,) sorted, corners (N, 4, 2) px.
"""

from __future__ import annotations

import difflib
from typing import Literal

import cv2
import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationInfo,
    field_validator,
    model_validator,
)

from vision_tracker.corners import refine_edges
from vision_tracker.detections import (
    Detections,
    merge,
    normalise,
    resolve,
    side_lengths,
    unexplained,
)
from vision_tracker.errors import DetectorConfigError
from vision_tracker.layout import TAG_FAMILY

__all__ = ["DETECTORS", "Detections", "DetectorConfig", "TagDetector", "merge", "normalise"]

FAMILIES = (
    "DICT_APRILTAG_16h5",
    "DICT_APRILTAG_25h9",
    "DICT_APRILTAG_36h10",
    "DICT_APRILTAG_36h11",
)
DETECTORS = ("aruco", "apriltag3", "auto")


class DetectorConfig(BaseModel):
    """How tags are found: detector, family, corner refinement, expected tag sizes (px), and
    each detector's settings."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    detector: Literal["aruco", "apriltag3", "auto"] = "auto"
    family: str = TAG_FAMILY
    # edges: lines fitted to the tag's edges, after either detector (best on the hard frames);
    # the others are cv2.aruco's own (aruco only; AprilTag 3 then keeps its corners)
    corner_refinement: Literal["edges", "none", "subpix", "contour", "apriltag"] = "edges"
    min_tag_side_px: float = Field(10.0, gt=2)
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
    # AprilTag 3: full resolution finds 12 px tags (decimating by 2 loses half of them)
    apriltag3_decimate: float = Field(1.0, ge=1, le=4)
    apriltag3_sigma: float = Field(0.0, ge=0, le=3)  # blur (px) before finding quads
    apriltag3_sharpening: float = Field(0.25, ge=0, le=1)
    apriltag3_max_hamming: int = Field(2, ge=0, le=2)  # bits corrected in a tag's code

    @field_validator("family")
    @classmethod
    def _known_family(cls, value: str, info: ValidationInfo) -> str:
        if value not in FAMILIES:
            close = difflib.get_close_matches(value, FAMILIES, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else f"; one of {', '.join(FAMILIES)}"
            raise ValueError(f"unknown tag family {value!r}{hint}")
        if info.data.get("detector", "aruco") != "aruco":
            from vision_tracker.apriltag3 import library_family

            try:
                library_family(value)
            except DetectorConfigError as error:
                raise ValueError(str(error)) from None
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


class TagDetector:
    """Finds tags in grey-scale images, in the whole frame or in square regions around points,
    with the detector the configuration names."""

    def __init__(self, config: DetectorConfig | None = None) -> None:
        from vision_tracker.apriltag3 import AprilTag3Tags
        from vision_tracker.aruco import ArucoTags

        self.config = config or DetectorConfig()
        self.dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.config.family))
        kind = self.config.detector
        self._aruco = ArucoTags(self.config, self.dictionary) if kind != "apriltag3" else None
        self._apriltag3 = AprilTag3Tags(self.config) if kind != "aruco" else None

    def detect(
        self, gray: np.ndarray, expected: np.ndarray | None = None, whole_frame: bool = True
    ) -> Detections:
        """Every tag of the family in a grey-scale image (H x W uint8).

        ``auto``, unless aruco found every ``expected`` id (the tag ids the caller looks
        for; None: some are always missing), runs AprilTag 3 on the regions of the quads
        aruco could not read, then, if an expected id is still missing and ``whole_frame``,
        on the whole frame (slow on noisy frames: about a second at 1080p here).
        """
        _check_gray(gray)
        if self._aruco is None:
            return self._refined(gray, self._apriltag3.detect(gray))
        found = self._aruco.detect(gray, self.config.threshold_window_px)
        unread = self._tag_sized(unexplained(found.candidates, found))
        if self._apriltag3 is not None and not _all_found(found, expected) and len(unread):
            side = max(
                self.config.region_side_px, int(np.ceil(2.2 * np.median(side_lengths(unread))))
            )
            more = _in_regions(gray, unread.mean(axis=1), side, self._apriltag3.detect)
            found = merge(found, more)
            unread = unexplained(unread, found)
        if self._apriltag3 is not None and not _all_found(found, expected) and whole_frame:
            found = merge(found, self._apriltag3.detect(gray))
            unread = unexplained(unread, found)
        return self._refined(gray, Detections(found.ids, found.corners, unread))

    def _tag_sized(self, quads: np.ndarray) -> np.ndarray:
        """The quads whose sides lie within the configured tag sizes."""
        sides = side_lengths(quads)
        fits = (sides >= self.config.min_tag_side_px) & (sides <= self.config.max_tag_side_px)
        return quads[fits]

    def detect_near(
        self,
        gray: np.ndarray,
        points_px: np.ndarray,
        side_px: int | None = None,
        expected: np.ndarray | None = None,
    ) -> Detections:
        """Tags within square regions (``side_px``, by default ``region_side_px``) centred on
        points (M, 2), the tag expected in each given by ``expected`` (M,) (None: any).

        The regions are cut out with one fancy-indexing gather, tiled into a mosaic with
        white gutters and searched together: aruco with the quick threshold window, then
        with every window on the regions that missed, then (``auto``) AprilTag 3 on the
        regions that still missed.
        """
        _check_gray(gray)
        points = np.asarray(points_px, dtype=np.float64).reshape(-1, 2)
        wanted = None if expected is None else np.asarray(expected, np.int64).reshape(-1)
        side = int(side_px or self.config.region_side_px)
        found, missed = Detections.empty(), np.ones(len(points), bool)
        for search in self._region_searches():
            if not missed.any():
                break
            rows = np.flatnonzero(missed)
            more = _in_regions(gray, points[rows], side, search)
            found = merge(found, more)
            holds = _found_in(more, points[rows], side, None if wanted is None else wanted[rows])
            missed[rows] = ~holds
        return self._refined(gray, Detections(found.ids, found.corners))

    def _region_searches(self):
        """The searches a region goes through until its tag is found, cheapest first."""
        searches = []
        if self._aruco is not None:
            aruco, c = self._aruco, self.config
            searches.append(lambda image: aruco.detect(image, c.region_threshold_window_px))
            searches.append(lambda image: aruco.detect(image, c.threshold_window_px))
        if self._apriltag3 is not None:
            searches.append(self._apriltag3.detect)
        return searches

    def _refined(self, gray: np.ndarray, found: Detections) -> Detections:
        """The detections with corners refined from the tags' edges (``edges``)."""
        if self.config.corner_refinement != "edges" or len(found) == 0:
            return found
        cells = self.dictionary.markerSize + 2
        return Detections(found.ids, refine_edges(gray, found.corners, cells), found.candidates)


def _check_gray(gray: np.ndarray) -> None:
    """Refuse anything but a grey-scale uint8 image."""
    if gray.ndim != 2 or gray.dtype != np.uint8:
        raise DetectorConfigError(
            f"the detector needs a grey-scale uint8 image, not {gray.dtype} {gray.shape}"
        )


def _all_found(found: Detections, expected: np.ndarray | None) -> bool:
    """Whether every expected id was found (never, when nothing is expected in particular)."""
    return expected is not None and bool(np.isin(expected, found.ids).all())


def _found_in(found: Detections, points: np.ndarray, side: int, wanted) -> np.ndarray:
    """Per region (M,): whether it holds its wanted tag (or, wanted None, any tag)."""
    if len(found) == 0:
        return np.zeros(len(points), bool)
    inside = (np.abs(found.centres[None, :, :] - points[:, None, :]) <= side / 2).all(axis=-1)
    if wanted is not None:
        inside &= found.ids[None, :] == wanted[:, None]
    return inside.any(axis=1)


def _in_regions(gray: np.ndarray, points: np.ndarray, side: int, search) -> Detections:
    """``search`` run once on a mosaic of the regions around points, mapped back to the frame."""
    patches, origin = _cut_regions(gray, points, side)
    mosaic, per_row = _tile(patches)
    return resolve(_back_to_frame(search(mosaic), origin, per_row, side))


GUTTER_PX = 8  # white space between the regions of a mosaic


def _cut_regions(gray: np.ndarray, points: np.ndarray, side: int):
    """Square patches (M, side, side) centred on points, kept inside the frame, and their origins
    (one gather of whole windows when the frame holds a region, else of pixels)."""
    h, w = gray.shape
    origin = np.round(points - side / 2).astype(np.int64)
    origin[:, 0] = np.clip(origin[:, 0], 0, max(w - side, 0))
    origin[:, 1] = np.clip(origin[:, 1], 0, max(h - side, 0))
    if h >= side and w >= side:
        windows = np.lib.stride_tricks.sliding_window_view(gray, (side, side))
        return windows[origin[:, 1], origin[:, 0]], origin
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
        return Detections.empty()
    cell = side + GUTTER_PX
    centre = found.centres - GUTTER_PX
    tile_xy = np.floor(centre / cell).astype(np.int64)
    tile = tile_xy[:, 1] * per_row + tile_xy[:, 0]
    inside = (tile >= 0) & (tile < len(origin)) & (tile_xy[:, 0] < per_row)
    tile = np.where(inside, tile, 0)
    offset = origin[tile] - (tile_xy * cell + GUTTER_PX)
    corners = found.corners + offset[:, None, :]
    return Detections(found.ids[inside], corners[inside])

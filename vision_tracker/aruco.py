"""cv2.aruco's tag detector, tuned for small tags: parameters from the configuration, per size.

Size limits are given to OpenCV as shares of the image's longest side, so one detector is
kept per (image size, threshold windows). Its rejected candidates (quads that did not
decode) come back as ``Detections.candidates``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import cv2
import numpy as np

from vision_tracker.detections import Detections, normalise

if TYPE_CHECKING:
    from vision_tracker.tag_detector import DetectorConfig

REFINEMENTS = {
    "none": cv2.aruco.CORNER_REFINE_NONE,
    "edges": cv2.aruco.CORNER_REFINE_NONE,  # the edge fit runs after detection
    "subpix": cv2.aruco.CORNER_REFINE_SUBPIX,
    "contour": cv2.aruco.CORNER_REFINE_CONTOUR,
    "apriltag": cv2.aruco.CORNER_REFINE_APRILTAG,
}
CACHE_SIZE = 64  # region mosaics come in many sizes; keep the detector cache small


class ArucoTags:
    """Finds tags of the configured family with cv2.aruco in grey-scale images."""

    def __init__(self, config: DetectorConfig, dictionary: cv2.aruco.Dictionary) -> None:
        self.config = config
        self.dictionary = dictionary
        self._detectors: dict[tuple[int, int, tuple[int, ...]], cv2.aruco.ArucoDetector] = {}

    def detect(self, gray: np.ndarray, windows: tuple[int, ...]) -> Detections:
        """Every tag in the image with these adaptive-threshold windows (px), and candidates."""
        corners, ids, rejected = self._detector_for(gray.shape, windows).detectMarkers(gray)
        found = normalise(corners, ids)
        quads = np.asarray(rejected, dtype=np.float64).reshape(-1, 4, 2)
        return Detections(found.ids, found.corners, quads)

    def _detector_for(
        self, shape: tuple[int, ...], windows: tuple[int, ...]
    ) -> cv2.aruco.ArucoDetector:
        """A detector whose size limits (given in px) match this image size."""
        key = (int(shape[0]), int(shape[1]), windows)
        if key not in self._detectors:
            if len(self._detectors) >= CACHE_SIZE:
                self._detectors.clear()
            self._detectors[key] = cv2.aruco.ArucoDetector(
                self.dictionary, self._parameters(max(key[:2]), windows)
            )
        return self._detectors[key]

    def _parameters(
        self, longest_side_px: int, windows: tuple[int, ...]
    ) -> cv2.aruco.DetectorParameters:
        """Detector parameters for small tags: few threshold windows, the chosen refinement."""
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

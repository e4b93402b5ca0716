"""AprilTag 3 (the C library, through pupil-apriltags) as a tag detector with our conventions.

Three things differ from cv2.aruco and are put right here: AprilTag 3 places pixel
centres at +0.5 (its corners sit half a pixel right and down of ours), it lists a tag's
corners in another order (ours is TL, TR, BR, BL: its [1, 0, 3, 2]), and it has no 36h10
family. pupil-apriltags 1.0.4 also drops ``decode_sharpening`` to a whole number and frees
a detector's families before the detector (a crash when a detector is released, often at
exit); the sharpening is set on the C struct, and detectors are released in the right order.
"""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING

import numpy as np

from vision_tracker.detections import Detections, side_lengths
from vision_tracker.errors import DetectorConfigError

if TYPE_CHECKING:
    from vision_tracker.tag_detector import DetectorConfig

FAMILIES = {
    "DICT_APRILTAG_16h5": "tag16h5",
    "DICT_APRILTAG_25h9": "tag25h9",
    "DICT_APRILTAG_36h11": "tag36h11",
}
CORNER_ORDER = [1, 0, 3, 2]  # AprilTag 3's corners -> TL, TR, BR, BL
PIXEL_CENTRE = 0.5  # AprilTag 3's pixel (0, 0) spans 0..1; ours is centred on 0


def library_family(family: str) -> str:
    """AprilTag 3's name of a cv2.aruco family; the error says which families it has."""
    if family not in FAMILIES:
        raise DetectorConfigError(
            f"AprilTag 3 (detector apriltag3 or auto) has no "
            f"{family.removeprefix('DICT_APRILTAG_')} family (it has "
            f"{', '.join(f.removeprefix('DICT_APRILTAG_') for f in FAMILIES)}); use the aruco "
            "detector for it"
        )
    return FAMILIES[family]


class AprilTag3Tags:
    """Finds tags of the configured family with AprilTag 3 in grey-scale images."""

    def __init__(self, config: DetectorConfig) -> None:
        import pupil_apriltags

        self.config = config
        self._detector = pupil_apriltags.Detector(
            families=library_family(config.family),
            nthreads=1,
            quad_decimate=config.apriltag3_decimate,
            quad_sigma=config.apriltag3_sigma,
            refine_edges=1,
        )
        self._detector.tag_detector_ptr.contents.decode_sharpening = config.apriltag3_sharpening
        weakref.finalize(self, _release, self._detector)

    def detect(self, gray: np.ndarray) -> Detections:
        """Every tag in the image with at most ``apriltag3_max_hamming`` corrected bits and a
        side within the configured limits."""
        found = self._detector.detect(np.ascontiguousarray(gray))
        kept = [d for d in found if d.hamming <= self.config.apriltag3_max_hamming]
        if not kept:
            return Detections.empty()
        ids = np.array([d.tag_id for d in kept], dtype=np.int64)
        corners = np.array([d.corners for d in kept], dtype=np.float64)[:, CORNER_ORDER]
        corners -= PIXEL_CENTRE
        sides = side_lengths(corners)
        fits = (sides >= self.config.min_tag_side_px) & (sides <= self.config.max_tag_side_px)
        order = np.argsort(ids[fits], kind="stable")
        return Detections(ids[fits][order], corners[fits][order])


def _release(detector) -> None:
    """Free a pupil-apriltags detector: the C detector first, then its families."""
    lib, pointer = detector.libc, detector.tag_detector_ptr
    if pointer is None:
        return
    detector.tag_detector_ptr = None  # the bindings' own __del__ then does nothing
    lib.apriltag_detector_destroy.restype = None
    lib.apriltag_detector_destroy(pointer)
    for name, family in detector.tag_families.items():
        destroy = getattr(lib, f"{name}_destroy")
        destroy.restype = None
        destroy(family)

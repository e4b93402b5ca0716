"""Camera intrinsics from views of a ChArUco board: focal length, principal point, lens distortion.

Film a printed ChArUco board (a chessboard with an ArUco marker in each white square) held
at several places and angles across the view; every view's chessboard corners, found and
identified by ``cv2.aruco.CharucoDetector``, go into ``cv2.calibrateCamera``. The result is
an ``Intrinsics`` the arena calibration uses to undistort before mapping to millimetres.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator

from vision_tracker.arena import Intrinsics
from vision_tracker.errors import ArenaCalibrationError

MIN_CORNERS_PER_VIEW = 8
MIN_VIEWS = 3


class CharucoBoardSpec(BaseModel):
    """A ChArUco board: squares across and down, square and marker sides (mm), marker family."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    squares_x: int = Field(7, ge=3)
    squares_y: int = Field(5, ge=3)
    square_mm: float = Field(80.0, gt=0)
    marker_mm: float = Field(60.0, gt=0)
    dictionary: str = Field("DICT_5X5_100", validate_default=True)

    @field_validator("marker_mm")
    @classmethod
    def _marker_fits(cls, marker_mm: float, info: ValidationInfo) -> float:
        square_mm = info.data.get("square_mm")
        if square_mm is not None and not marker_mm < square_mm:
            raise ValueError(
                f"a marker ({marker_mm:g} mm) must be smaller than a square ({square_mm:g} mm)"
            )
        return marker_mm

    @field_validator("dictionary")
    @classmethod
    def _known_dictionary(cls, value: str, info: ValidationInfo) -> str:
        if not value.startswith("DICT_") or not hasattr(cv2.aruco, value):
            raise ValueError(f"unknown marker dictionary {value!r} (for example DICT_5X5_100)")
        markers = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, value)).bytesList.shape[0]
        across, down = info.data.get("squares_x"), info.data.get("squares_y")
        if across is not None and down is not None and across * down // 2 > markers:
            raise ValueError(
                f"{value} has {markers} markers; a {across}x{down} board needs {across * down // 2}"
            )
        return value

    def board(self) -> cv2.aruco.CharucoBoard:
        """The OpenCV board object (lengths in mm)."""
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard(
            (self.squares_x, self.squares_y), self.square_mm, self.marker_mm, dictionary
        )

    def image(self, px_per_square: int = 100) -> np.ndarray:
        """A picture of the board (uint8), squares only, for printing or for the virtual camera."""
        size = (self.squares_x * px_per_square, self.squares_y * px_per_square)
        return self.board().generateImage(size, marginSize=0)


def find_board(gray: np.ndarray, spec: CharucoBoardSpec) -> tuple[np.ndarray, np.ndarray]:
    """Chessboard corners of one view: board points (N, 3) mm and image points (N, 2) px."""
    board = spec.board()
    corners, ids, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(gray)
    if ids is None or len(ids) < MIN_CORNERS_PER_VIEW:
        return np.zeros((0, 3)), np.zeros((0, 2))
    objects, images = board.matchImagePoints(corners, ids)
    return objects.reshape(-1, 3), images.reshape(-1, 2)


def calibrate_intrinsics(
    views: Iterable[np.ndarray],
    spec: CharucoBoardSpec,
    progress: Callable[[int], None] | None = None,
    fit_k3: bool = False,
) -> Intrinsics:
    """Intrinsics from grey-scale views (H x W uint8) of the board; needs 3 or more good views.

    The sixth-order radial term k3 stays 0 unless ``fit_k3``: few views of an ordinary lens
    cannot pin it down, and a free k3 trades off against k1 and k2.
    """
    objects, images, size, skipped = [], [], None, 0
    for index, gray in enumerate(views):
        shape = (gray.shape[1], gray.shape[0])
        if size is not None and shape != size:
            raise ArenaCalibrationError(
                f"view {index} is {shape[0]}x{shape[1]}, the others {size[0]}x{size[1]}"
            )
        size = shape
        board_mm, image_px = find_board(gray, spec)
        if len(board_mm) >= MIN_CORNERS_PER_VIEW:
            objects.append(board_mm.astype(np.float32))
            images.append(image_px.astype(np.float32))
        else:
            skipped += 1
        if progress is not None:
            progress(1)
    if len(objects) < MIN_VIEWS:
        raise ArenaCalibrationError(
            f"the ChArUco board was found in {len(objects)} views ({skipped} without enough "
            f"corners); at least {MIN_VIEWS} are needed"
        )
    flags = 0 if fit_k3 else cv2.CALIB_FIX_K3
    rms, matrix, dist, _, _ = cv2.calibrateCamera(objects, images, size, None, None, flags=flags)
    return Intrinsics(
        camera_matrix=tuple(tuple(float(v) for v in row) for row in matrix),
        dist_coeffs=tuple(float(v) for v in np.ravel(dist)[:5]),
        image_size=(int(size[0]), int(size[1])),
        rms_px=float(rms),
    )

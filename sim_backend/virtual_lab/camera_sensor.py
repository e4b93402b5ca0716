"""The virtual camera's sensor: lens, blur, uneven light and noise applied to an ideal canvas.

The ideal canvas is what a perfect pinhole lens projects (float32 grey levels, with a margin
that gives a barrel lens its wider view). ``expose`` gives the sensor's values over any box
of the frame from the canvas around it, so a frame exposed whole and one exposed patch by
patch agree; ``add_noise`` adds sensor noise cut from a bank drawn once per seed.
"""

from __future__ import annotations

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

NOISE_SHIFT = 128  # the noise bank is this many px wider and taller than a frame
NOISE_BANK_KEY = 0x4E4F4953  # keeps the bank's seed apart from the per-frame (seed, index)


class Imaging(BaseModel):
    """How the sensor degrades the picture: blur (px), noise (grey levels), light, exposure
    (a gain), and for colour frames the white balance (r, g, b gains) and the shutter time
    (s) the robots' LEDs are integrated over."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    blur_sigma_px: float = Field(0.0, ge=0)
    noise_sigma: float = Field(0.0, ge=0)
    vignetting: float = Field(0.0, ge=0, lt=1)
    light_gradient: float = Field(0.0, gt=-1, lt=1)
    exposure: float = Field(1.0, gt=0)
    colour: bool = False
    white_balance: tuple[float, float, float] = (1.0, 1.0, 1.0)
    exposure_time_s: float = Field(0.030, gt=0, le=1.0)

    @field_validator("white_balance")
    @classmethod
    def _positive_gains(cls, value: tuple[float, float, float]) -> tuple[float, float, float]:
        if not all(0 < gain <= 4 for gain in value):
            raise ValueError(f"each white balance gain must be > 0 and <= 4, got {value}")
        return value


Box = tuple[int, int, int, int]  # x0, y0, x1, y1 in frame pixels, end exclusive


class Sensor:
    """A sensor of ``size`` (width, height px) behind a lens (K, distortion), with imaging flaws."""

    def __init__(
        self,
        size: tuple[int, int],
        camera_matrix: np.ndarray,
        dist_coeffs: np.ndarray,
        imaging: Imaging,
    ) -> None:
        self.width, self.height = size
        self.imaging = imaging
        self.pad, self.lens_map = _lens(size, camera_matrix, dist_coeffs)
        self.gain = _light_field(size, imaging)
        sigma = imaging.blur_sigma_px
        # the kernel cv2 would pick for float images, fixed so that patches use the same one
        self.blur_radius = (int(round(sigma * 8 + 1)) | 1) // 2 if sigma > 0 else 0
        self._bank: tuple[int, np.ndarray, np.ndarray] | None = None

    @property
    def frame_box(self) -> Box:
        """The whole frame as a box."""
        return 0, 0, self.width, self.height

    def expose(self, ideal: np.ndarray, box: Box) -> np.ndarray:
        """The sensor's noiseless values (float32) over a box of the frame: lens, blur, light.

        The result may be a view of ``ideal``; do not write to it.
        """
        x0, y0, x1, y1 = box
        r = self.blur_radius
        cx0, cy0 = max(x0 - r, 0), max(y0 - r, 0)
        cx1, cy1 = min(x1 + r, self.width), min(y1 + r, self.height)
        if self.lens_map is None:
            image = ideal[cy0:cy1, cx0:cx1]
        else:
            mapx, mapy = self.lens_map
            image = cv2.remap(
                ideal, mapx[cy0:cy1, cx0:cx1], mapy[cy0:cy1, cx0:cx1], cv2.INTER_LINEAR
            )
        if r:
            sigma = self.imaging.blur_sigma_px
            image = cv2.GaussianBlur(image, (2 * r + 1, 2 * r + 1), sigma)
        image = image[y0 - cy0 : y1 - cy0, x0 - cx0 : x1 - cx0]
        if self.gain is not None:
            image = image * self.gain[y0:y1, x0:x1]
        return image

    def add_noise(self, image: np.ndarray, seed: int, frame_index: int) -> None:
        """Add sensor noise to a frame (uint8, in place): a window of the seed's bank per frame.

        The bank holds rounded normal draws (sd ``noise_sigma``) split into positive and
        negative parts, so two saturating 8-bit adds give the clipped sum exactly.
        """
        if self.imaging.noise_sigma == 0:
            return
        up, down = self._noise_bank(int(seed))
        dy, dx = np.random.default_rng([int(seed), int(frame_index)]).integers(0, NOISE_SHIFT, 2)
        h, w = image.shape
        cv2.add(image, up[dy : dy + h, dx : dx + w], dst=image)
        cv2.subtract(image, down[dy : dy + h, dx : dx + w], dst=image)

    def _noise_bank(self, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """The seed's noise bank (positive, negative parts, uint8), drawn once and kept."""
        if self._bank is None or self._bank[0] != seed:
            rng = np.random.default_rng([seed, 0, NOISE_BANK_KEY])
            shape = (self.height + NOISE_SHIFT, self.width + NOISE_SHIFT)
            draws = rng.standard_normal(shape, dtype=np.float32)
            levels = np.rint(draws * np.float32(self.imaging.noise_sigma))
            up = np.clip(levels, 0, 255).astype(np.uint8)
            down = np.clip(-levels, 0, 255).astype(np.uint8)
            self._bank = (seed, up, down)
        return self._bank[1], self._bank[2]


def quantise(values: np.ndarray) -> np.ndarray:
    """Sensor values (float grey levels) as 8-bit pixels, rounded (half to even) and clipped."""
    return cv2.add(values, 0.0, dtype=cv2.CV_8U)


def _lens(
    size: tuple[int, int], camera_matrix: np.ndarray, dist_coeffs: np.ndarray
) -> tuple[int, tuple[np.ndarray, np.ndarray] | None]:
    """The ideal canvas's margin (px) and, with a distorting lens, the remap from it.

    For every output pixel the map holds where it samples the ideal (undistorted) canvas;
    the margin gives a barrel lens the wider view it needs.
    """
    if not np.any(dist_coeffs):
        return 0, None
    w, h = size
    grid = np.stack(np.meshgrid(np.arange(w), np.arange(h)), axis=-1).astype(np.float64)
    ideal = cv2.undistortPoints(
        grid.reshape(-1, 1, 2), camera_matrix, dist_coeffs, P=camera_matrix
    ).reshape(h, w, 2)
    mapx, mapy = ideal[..., 0], ideal[..., 1]
    overshoot = max(-mapx.min(), -mapy.min(), mapx.max() - w, mapy.max() - h, 0.0)
    pad = int(np.ceil(overshoot)) + 2
    return pad, ((mapx + pad).astype(np.float32), (mapy + pad).astype(np.float32))


def _light_field(size: tuple[int, int], imaging: Imaging) -> np.ndarray | None:
    """Per-pixel gain (H x W float32) for vignetting, a left-right gradient and exposure."""
    im = imaging
    if im.vignetting == 0 and im.light_gradient == 0 and im.exposure == 1:
        return None
    w, h = size
    x = np.linspace(-1, 1, w, dtype=np.float32)[None, :]
    y = np.linspace(-1, 1, h, dtype=np.float32)[:, None]
    radius2 = (x**2 + y**2) / 2
    return (im.exposure * (1 - im.vignetting * radius2) * (1 + im.light_gradient * x)).astype(
        np.float32
    )

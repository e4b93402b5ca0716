"""Light fields over the arena and the robots' integer light readings (get_ambientlight()).

Fields are in light units over arena millimetres. Built-in fields (parabolic well, modified
Rastrigin, image light map) evaluate inside compiled kernels; any Python callable
``f(x_mm, y_mm) -> light`` works too, evaluated with numpy on whole (runs, robots) arrays.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numba
import numpy as np

from sim_backend.world.errors import FieldError
from sim_backend.world.jit import NO_REFCOUNT
from vision_tracker.layout import ARENA_HEIGHT_MM, ARENA_WIDTH_MM

LIGHT_MAX = 1023
PARABOLIC, RASTRIGIN, IMAGE, CALLABLE = 0, 1, 2, 3
FIELD_CODES = {"parabolic": PARABOLIC, "rastrigin": RASTRIGIN, "image": IMAGE}


def parabolic(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Kilombo's default well: (x^2 + y^2) / 1000, x and y in mm."""
    return (np.square(x) + np.square(y)) / 1000.0


def rastrigin(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The thesis's modified Rastrigin: 20 + sum of u^2 - 10 cos(pi/2 u), u = coordinate / 100."""
    u, v = np.asarray(x) / 100.0, np.asarray(y) / 100.0
    return 20.0 + u * u - 10.0 * np.cos(0.5 * np.pi * u) + v * v - 10.0 * np.cos(0.5 * np.pi * v)


def _rastrigin_1d_minimum_offset() -> float:
    """The u of the 1-D local minimum near u = 4 (Newton on 2u + 5 pi sin(pi u / 2) = 0)."""
    u = 4.0
    for _ in range(50):
        g = 2.0 * u + 5.0 * math.pi * math.sin(0.5 * math.pi * u)
        dg = 2.0 + 2.5 * math.pi * math.pi * math.cos(0.5 * math.pi * u)
        u -= g / dg
    return u


RASTRIGIN_SIDE_MM = 100.0 * _rastrigin_1d_minimum_offset()


def rastrigin_minima() -> np.ndarray:
    """The nine minima (mm), shape (9, 2): global at the centre, then second, then third level."""
    s = RASTRIGIN_SIDE_MM
    return np.array(
        [[0, 0], [s, 0], [-s, 0], [0, s], [0, -s], [s, s], [-s, s], [s, -s], [-s, -s]],
        dtype=float,
    )


@dataclass(frozen=True)
class LightField:
    """A light field: a built-in kind (with an image for ``image``) or a Python callable."""

    kind: str = "parabolic"
    image: np.ndarray = field(default_factory=lambda: np.zeros((1, 1)))
    function: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None
    arena_mm: tuple[float, float] = (ARENA_WIDTH_MM, ARENA_HEIGHT_MM)

    @property
    def code(self) -> int:
        """The kernel's code for this field (CALLABLE when it needs Python)."""
        return CALLABLE if self.function is not None else FIELD_CODES[self.kind]

    def values(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The true (real-valued) field at arena positions in mm; ``x`` and ``y`` broadcast."""
        try:
            x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        except ValueError:
            raise FieldError(
                f"light field positions: x of shape {np.shape(x)} and y of shape "
                f"{np.shape(y)} do not broadcast to one shape"
            ) from None
        if self.function is not None:
            return np.array(np.broadcast_to(self.function(x, y), x.shape), dtype=float)
        out = np.empty(x.shape)
        _field_many(
            self.code,
            self.image,
            self.arena_mm[0],
            self.arena_mm[1],
            x.ravel(),
            y.ravel(),
            out.reshape(-1),
        )
        return out


def image_field(
    image: np.ndarray, arena_mm: tuple[float, float], scale: float = 1023.0 / 255.0
) -> LightField:
    """A grey-scale light map (row 0 at the top, +y) stretched over the arena, times ``scale``."""
    data = np.asarray(image, dtype=float)
    if data.ndim != 2 or min(data.shape) < 1:
        raise FieldError(f"a light map must be a 2-D grey-scale image, got shape {data.shape}")
    return LightField(kind="image", image=np.ascontiguousarray(data * scale), arena_mm=arena_mm)


@numba.njit(**NO_REFCOUNT)
def field_at(code, image, width, height, x, y):
    """The field value at one point; ``code`` selects parabolic, Rastrigin or image."""
    if code == PARABOLIC:
        return (x * x + y * y) / 1000.0
    if code == RASTRIGIN:
        u = x / 100.0
        v = y / 100.0
        return (
            20.0
            + u * u
            - 10.0 * math.cos(0.5 * math.pi * u)
            + v * v
            - 10.0 * math.cos(0.5 * math.pi * v)
        )
    rows, cols = image.shape
    col = int((x / width + 0.5) * cols)
    row = int((0.5 - y / height) * rows)
    col = min(max(col, 0), cols - 1)
    row = min(max(row, 0), rows - 1)
    return image[row, col]


@numba.njit(cache=True, error_model="numpy")
def _field_many(code, image, width, height, xs, ys, out):
    """field_at over flat arrays."""
    for i in range(xs.size):
        out[i] = field_at(code, image, width, height, xs[i], ys[i])


@numba.njit(cache=True, inline="always", error_model="numpy")
def quantise(value):
    """get_ambientlight(): truncate to an integer and clamp to 0..1023."""
    if value <= 0.0:
        return 0
    if value >= LIGHT_MAX:
        return LIGHT_MAX
    return int(value)


def quantise_array(values: np.ndarray) -> np.ndarray:
    """get_ambientlight() over an array: truncation to an integer, clamped to 0..1023 (int16)."""
    return np.clip(np.trunc(values), 0, LIGHT_MAX).astype(np.int16)

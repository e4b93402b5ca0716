"""The frame contract: an image with its timestamp, and how plain objects become frames.

A colour image is kept beside its grey one (``Frame.colour``): the tracker reads the robots'
LEDs from it; grey consumers use ``Frame.image``.

Any iterator may feed the tracker if each item is either a ``Frame``, an object with
attributes ``image`` (an H x W or H x W x 3 uint8 numpy array) and ``t_s`` (seconds, float),
or a pair ``(image, t_s)``. The virtual camera of the simulator yields such objects.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from vision_tracker.errors import SourceReadError


@dataclass(frozen=True)
class Frame:
    """One camera frame: a grey-scale image (H x W uint8), its time (s), its sequence number
    and, from a colour camera, the colour image it came from (H x W x 3 BGR uint8)."""

    image: np.ndarray
    t_s: float
    index: int
    colour: np.ndarray | None = None


def to_gray(image: np.ndarray) -> np.ndarray:
    """A uint8 grey-scale view of an image given as grey, BGR or BGRA."""
    if image.ndim == 2:
        return image
    if image.ndim == 3 and image.shape[2] == 3:
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if image.ndim == 3 and image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY)
    if image.ndim == 3 and image.shape[2] == 1:
        return image[:, :, 0]
    raise SourceReadError(f"an image of shape {image.shape} is neither grey nor colour")


def as_frame(item: Any, index: int) -> Frame:
    """A ``Frame`` from any item of the frame contract; the error names the item's position."""
    if isinstance(item, Frame):
        return item
    own_index = index
    if isinstance(item, tuple) and len(item) == 2:
        image, t_s = item
    elif hasattr(item, "image") and hasattr(item, "t_s"):
        image, t_s = item.image, item.t_s
        own_index = getattr(item, "index", index)
    else:
        raise SourceReadError(
            f"frame {index}: expected a Frame, an object with .image and .t_s, or (image, t_s); "
            f"got {type(item).__name__}"
        )
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
        kind = getattr(image, "dtype", type(image).__name__)
        raise SourceReadError(f"frame {index}: the image must be a uint8 numpy array, not {kind}")
    try:
        t = float(t_s)
    except (TypeError, ValueError):
        raise SourceReadError(f"frame {index}: timestamp {t_s!r} is not a number") from None
    return Frame(to_gray(image), t, int(own_index), colour_of(image))


def colour_of(image: np.ndarray) -> np.ndarray | None:
    """The BGR image of a colour image (BGRA loses its alpha), None for a grey one."""
    if image.ndim == 3 and image.shape[2] == 3:
        return image
    if image.ndim == 3 and image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    return None

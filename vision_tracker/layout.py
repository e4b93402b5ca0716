"""The thesis arena and its corner tags: the one home of these defaults (millimetres).

A 1113 x 889 mm whiteboard centred at the origin (x right, y up) with an AprilTag 36h11 near
each corner: 60 mm tags whose centres sit 50 mm in from the board's edges. The four highest
ids of the family mark the corners, so robots may use ids 0..582. The tracker's arena layout,
the virtual camera's scene and the simulated world all take their defaults from here, and
the tag family (``TAG_FAMILY``, cv2.aruco's name) is the default of every detector and command.
"""

from __future__ import annotations

TAG_FAMILY = "DICT_APRILTAG_36h11"  # of the corner tags and the robots' tags
ARENA_WIDTH_MM = 1113.0
ARENA_HEIGHT_MM = 889.0
CORNER_TAG_IDS = (583, 584, 585, 586)
CORNER_TAG_SIZE_MM = 60.0
CORNER_TAG_INSET_MM = 50.0


def corner_tag_centres(
    width_mm: float = ARENA_WIDTH_MM,
    height_mm: float = ARENA_HEIGHT_MM,
    inset_mm: float = CORNER_TAG_INSET_MM,
    tag_ids: tuple[int, ...] = CORNER_TAG_IDS,
) -> dict[int, tuple[float, float]]:
    """Centre (x_mm, y_mm) of each corner tag: bottom-left, bottom-right, top-right, top-left."""
    hx, hy = width_mm / 2 - inset_mm, height_mm / 2 - inset_mm
    centres = ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy))
    return dict(zip(tag_ids, centres, strict=True))

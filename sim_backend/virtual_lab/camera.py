"""The virtual overhead camera: renders a world state as frames with AprilTags and LEDs.

The scene is the thesis arena (``vision_tracker.layout``: a 1113 x 889 mm whiteboard centred
at the origin, x right, y up, millimetres) with a corner tag near each corner and every robot
drawn as a dark disc carrying its tag at true scale and heading, at the robot's height above
the floor. A pinhole camera (position, height, tilt, yaw, optional lens distortion) sees it;
blur, sensor noise, uneven light and exposure are options (``sensor``). Frames are
deterministic for a seed.

``render`` is the fast path: the empty arena is drawn and exposed once per camera, and each
frame redraws and re-exposes only the patches around the robots. ``render_reference`` draws
and exposes the whole frame; both give the same pixels (up to float rounding).

With ``Imaging.colour`` frames are colour (BGR): the grey scene through the white balance,
each robot's LED glowing at ``ArenaScene.led_offset_mm`` on its body (``led_glow``) with its
levels averaged over the exposure (``RobotPoses.led``), and each channel's own noise.

Each frame is a ``CameraFrame`` with ``image`` (H x W or H x W x 3 uint8) and ``t_s``
(seconds), the plain contract the tracker's iterator frame source accepts.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from sim_backend.errors import SimError
from sim_backend.virtual_lab.camera_sensor import Imaging, Sensor, quantise
from sim_backend.virtual_lab.drawing import (
    add_texture,
    fill_polygons,
    fill_quad,
    paste_picture,
    polygon_boxes,
    polygon_edges,
    tag_square,
)
from sim_backend.virtual_lab.led_glow import add_glows
from sim_backend.world.config import BODY_DIAMETER_MM
from vision_tracker.layout import (
    ARENA_HEIGHT_MM,
    ARENA_WIDTH_MM,
    CORNER_TAG_IDS,
    CORNER_TAG_INSET_MM,
    CORNER_TAG_SIZE_MM,
    TAG_FAMILY,
    corner_tag_centres,
)

RIM_POINTS = 48  # vertices of a robot's disc outline
DIRTY_MARGIN_PX = 6  # from a robot's outline to the last sensor pixel it can change, before blur


class CameraRenderError(SimError):
    """The virtual camera was given a world state it cannot draw."""


class CameraModel(BaseModel):
    """A pinhole camera above the arena: sensor size (px), position (mm), angles (deg), lens."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    width_px: int = Field(1920, ge=16)
    height_px: int = Field(1080, ge=16)
    x_mm: float = 0.0  # where the optical axis meets the floor
    y_mm: float = 0.0
    height_mm: float = Field(1500.0, gt=0)
    tilt_deg: float = Field(0.0, ge=-45, le=45)
    yaw_deg: float = 0.0
    focal_px: float | None = Field(None, gt=0)
    fit_margin: float = Field(1.04, gt=0)
    dist_coeffs: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)


class ArenaScene(BaseModel):
    """What lies under the camera: the arena, corner tags, robot bodies and their tags (mm)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    width_mm: float = Field(ARENA_WIDTH_MM, gt=0)
    height_mm: float = Field(ARENA_HEIGHT_MM, gt=0)
    family: str = TAG_FAMILY
    corner_tag_ids: tuple[int, int, int, int] = CORNER_TAG_IDS
    corner_tag_size_mm: float = Field(CORNER_TAG_SIZE_MM, gt=0)
    corner_tag_inset_mm: float = Field(CORNER_TAG_INSET_MM, ge=0)
    corner_tag_centres_mm: tuple[tuple[float, float], ...] | None = None  # overrides the inset
    robot_diameter_mm: float = Field(BODY_DIAMETER_MM, gt=0)
    tag_size_mm: float = Field(20.0, gt=0)
    tag_height_mm: float = Field(34.0, ge=0)
    floor_level: int = Field(205, ge=0, le=255)
    outside_level: int = Field(60, ge=0, le=255)
    body_level: int = Field(45, ge=0, le=255)
    # walls inside the arena (x_min, y_min, x_max, y_max mm), drawn flat at their own level
    obstacles: tuple[tuple[float, float, float, float], ...] = ()
    obstacle_level: int = Field(120, ge=0, le=255)
    # the LED on top of the body, in the robot's frame (mm forward, mm left of its centre):
    # beside the tag, toward the front edge
    led_offset_mm: tuple[float, float] = (14.5, 0.0)
    led_spot_mm: float = Field(0.7, gt=0)  # the glow's standard deviation on the body
    led_level_energy: float = Field(1.0, ge=0)  # one level's glow: floor-white x mm^2

    @field_validator("family")
    @classmethod
    def _known_family(cls, value: str) -> str:
        if not hasattr(cv2.aruco, value):
            raise ValueError(f"unknown tag family {value!r}")
        return value

    def corner_tag_positions(self) -> dict[int, tuple[float, float]]:
        """Centre (x_mm, y_mm) of each corner tag: bottom-left, bottom-right, top-right, top-left."""
        if self.corner_tag_centres_mm is not None:
            return dict(zip(self.corner_tag_ids, self.corner_tag_centres_mm, strict=True))
        return corner_tag_centres(
            self.width_mm, self.height_mm, self.corner_tag_inset_mm, self.corner_tag_ids
        )


@dataclass(frozen=True)
class CameraFrame:
    """One rendered frame: a grey (H x W) or colour (H x W x 3, BGR) uint8 image and its time
    in seconds."""

    image: np.ndarray
    t_s: float
    index: int = 0


@dataclass(frozen=True)
class RobotPoses:
    """Robot poses to draw: arrays of shape (robots,) in mm and radians CCW from +x.

    ``tag_size_mm`` (robots,) gives each robot's tag side; None: the scene's ``tag_size_mm``.
    ``led`` (robots, 3) is each LED's r, g, b level (0..3) averaged over the exposure
    (``led_patterns.exposed_levels``); None: every LED off. Only colour frames show it.
    """

    x_mm: np.ndarray
    y_mm: np.ndarray
    theta_rad: np.ndarray
    tag_ids: np.ndarray
    tag_size_mm: np.ndarray | None = None
    led: np.ndarray | None = None


def board_corners(
    width_mm: float, height_mm: float, centre_mm: tuple[float, float, float], angles_deg=(0, 0, 0)
) -> np.ndarray:
    """Corners (4, 3) TL, TR, BR, BL of a flat board turned by angles about x, y, z (degrees)."""
    ax, ay, az = np.deg2rad(angles_deg)
    rx = np.array([[1, 0, 0], [0, np.cos(ax), -np.sin(ax)], [0, np.sin(ax), np.cos(ax)]])
    ry = np.array([[np.cos(ay), 0, np.sin(ay)], [0, 1, 0], [-np.sin(ay), 0, np.cos(ay)]])
    rz = np.array([[np.cos(az), -np.sin(az), 0], [np.sin(az), np.cos(az), 0], [0, 0, 1]])
    hw, hh = width_mm / 2, height_mm / 2
    local = np.array([[-hw, hh, 0], [hw, hh, 0], [hw, -hh, 0], [-hw, -hh, 0]])
    return local @ (rz @ ry @ rx).T + np.asarray(centre_mm, dtype=np.float64)


class VirtualCamera:
    """Renders arena scenes as a camera would see them; deterministic for a seed.

    A camera renders one frame at a time: it draws robots on a canvas it keeps, so one
    camera must not be shared by threads rendering at once.
    """

    def __init__(
        self,
        camera: CameraModel | None = None,
        *,
        scene: ArenaScene | None = None,
        imaging: Imaging | None = None,
        seed: int = 0,
    ) -> None:
        self.camera = camera or CameraModel()
        self.scene = scene or ArenaScene()
        self.imaging = imaging or Imaging()
        self.seed = int(seed)
        self.camera_matrix = self._camera_matrix()
        self.dist_coeffs = np.array(self.camera.dist_coeffs, dtype=np.float64)
        self.rotation, self.translation = self._pose()
        self._dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.scene.family))
        self._cells = self._dictionary.markerSize + 2  # data bits plus the black border
        self._markers: dict[int, np.ndarray] = {}
        self.sensor = Sensor(
            (self.camera.width_px, self.camera.height_px),
            self.camera_matrix,
            self.dist_coeffs,
            self.imaging,
        )
        self._pad = self.sensor.pad

    # ---- geometry -------------------------------------------------------------------
    @property
    def centre_mm(self) -> np.ndarray:
        """Camera centre (x, y, z) in arena mm: ``height_mm`` up, its axis through (x_mm, y_mm)."""
        return -self.rotation.T @ self.translation

    def _camera_matrix(self) -> np.ndarray:
        """Intrinsics K; by default the focal length makes the whole arena fit the frame."""
        cam = self.camera
        focal = cam.focal_px
        if focal is None:
            fit_x = cam.width_px * cam.height_mm / (self.scene.width_mm * cam.fit_margin)
            fit_y = cam.height_px * cam.height_mm / (self.scene.height_mm * cam.fit_margin)
            focal = min(fit_x, fit_y)
        return np.array(
            [[focal, 0, (cam.width_px - 1) / 2], [0, focal, (cam.height_px - 1) / 2], [0, 0, 1]]
        )

    def _pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World-to-camera rotation R and translation t (OpenCV: x right, y down, z forward)."""
        nadir = np.diag([1.0, -1.0, -1.0])
        yaw = np.deg2rad(self.camera.yaw_deg)
        tilt = np.deg2rad(self.camera.tilt_deg)
        rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
        rx = np.array(
            [[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]]
        )
        rotation = rx @ rz @ nadir
        axis = rotation.T @ np.array([0.0, 0.0, 1.0])
        aim = np.array([self.camera.x_mm, self.camera.y_mm, 0.0])
        centre = aim - (self.camera.height_mm / -axis[2]) * axis
        return rotation, -rotation @ centre

    def project(self, points_mm: np.ndarray) -> np.ndarray:
        """Pixel positions (N, 2) of arena points (N, 3) in mm, through the lens (distorted)."""
        points = np.asarray(points_mm, dtype=np.float64).reshape(-1, 3)
        rvec, _ = cv2.Rodrigues(self.rotation)
        pixels, _ = cv2.projectPoints(
            points, rvec, self.translation, self.camera_matrix, self.dist_coeffs
        )
        return pixels.reshape(-1, 2)

    def _project_ideal(self, points_mm: np.ndarray) -> np.ndarray:
        """Undistorted pixel positions (..., 2) of points (..., 3) on the padded ideal canvas."""
        cam = points_mm @ self.rotation.T + self.translation
        if np.any(cam[..., 2] <= 1.0):
            raise CameraRenderError("a point of the scene lies behind the virtual camera")
        uv = cam[..., :2] / cam[..., 2:3]
        k = self.camera_matrix
        return np.stack(
            [
                k[0, 0] * uv[..., 0] + k[0, 2] + self._pad,
                k[1, 1] * uv[..., 1] + k[1, 2] + self._pad,
            ],
            axis=-1,
        )

    # ---- drawing ------------------------------------------------------------------------
    def _marker(self, tag_id: int) -> np.ndarray:
        """A tag's dark cells as a difference from white, 8 px per cell, float32 (cached)."""
        tag_id = int(tag_id)
        if tag_id not in self._markers:
            marker = cv2.aruco.generateImageMarker(
                self._dictionary, tag_id, self._cells * 8, borderBits=1
            )
            self._markers[tag_id] = marker.astype(np.float32) - np.float32(255)
        return self._markers[tag_id]

    def _tag_outlines(self, centres: np.ndarray, theta: np.ndarray, side, z: float) -> np.ndarray:
        """Arena corners (N, 2, 4, 3) of tags (one side, or one per tag): with their one-cell
        white margin, then without."""
        outer = np.asarray(side, np.float64) * (self._cells + 2) / self._cells
        squares = np.stack([tag_square(centres, theta, outer), tag_square(centres, theta, side)], 1)
        return np.concatenate([squares, np.full(squares.shape[:-1] + (1,), z)], axis=-1)

    def _draw_tags(self, canvas: np.ndarray, tag_ids: np.ndarray, quads_px: np.ndarray) -> None:
        """Draw tags at pixel quads (N, 2, 4, 2): a white square, then the tag's dark cells."""
        boxes = polygon_boxes(quads_px.reshape(-1, 4, 2), canvas.shape, 1).reshape(-1, 2, 4)
        for tag_id, (outer, inner), (outer_box, inner_box) in zip(
            tag_ids, quads_px, boxes.tolist(), strict=True
        ):
            fill_quad(canvas, outer, outer_box, 255.0)
            add_texture(canvas, self._marker(tag_id), inner, inner_box)

    def _robot_outlines(self, state: RobotPoses) -> np.ndarray:
        """Arena points (robots, RIM_POINTS + 8, 3) of each robot: disc rim, then tag corners."""
        sc = self.scene
        centres = np.column_stack([state.x_mm, state.y_mm]).astype(np.float64)
        angles = np.linspace(0, 2 * np.pi, RIM_POINTS, endpoint=False)
        rim = (sc.robot_diameter_mm / 2) * np.stack([np.cos(angles), np.sin(angles)], -1)
        discs = centres[:, None, :] + rim[None]
        discs = np.concatenate([discs, np.full(discs.shape[:-1] + (1,), sc.tag_height_mm)], -1)
        tags = self._tag_outlines(
            centres, np.asarray(state.theta_rad, float), _tag_sides(state, sc), sc.tag_height_mm
        )
        return np.concatenate([discs, tags.reshape(len(centres), 8, 3)], axis=1)

    def tag_corners_px(self, state: RobotPoses, *, ideal: bool = False) -> np.ndarray:
        """Where each robot's tag (its black square) lands: corners (robots, 4, 2) in px, in
        the tag's own order TL, TR, BR, BL; through the lens, or on the ideal canvas."""
        outlines = self._robot_outlines(state)[:, RIM_POINTS + 4 :]
        if ideal:
            return self._project_ideal(outlines)
        return self.project(outlines).reshape(outlines.shape[:-1] + (2,))

    def corner_tags_px(self) -> tuple[np.ndarray, np.ndarray]:
        """The arena's corner tags: their ids (4,) and corners (4, 4, 2) in frame px."""
        sc = self.scene
        positions = sc.corner_tag_positions()
        squares = self._tag_outlines(
            np.array(list(positions.values())), np.zeros(4), sc.corner_tag_size_mm, 0.0
        )[:, 1]
        return np.array(list(positions)), self.project(squares).reshape(4, 4, 2)

    def _draw_robots(self, canvas: np.ndarray, tag_ids: np.ndarray, outlines_px) -> None:
        """Draw robot bodies, then their tags, from their pixel outlines (robots, points, 2)."""
        fill_polygons(canvas, outlines_px[:, :RIM_POINTS], self.scene.body_level)
        self._draw_tags(canvas, tag_ids, outlines_px[:, RIM_POINTS:].reshape(-1, 2, 4, 2))

    def _draw_arena(self, canvas: np.ndarray) -> None:
        """Draw the floor, its obstacles and the corner tags on a canvas of the outside level."""
        sc = self.scene
        half = np.array([sc.width_mm, sc.height_mm]) / 2
        arena = polygon_edges(half, 32)
        arena_px = self._project_ideal(np.column_stack([arena, np.zeros(len(arena))]))
        fill_polygons(canvas, arena_px[None], sc.floor_level)
        for x0, y0, x1, y1 in sc.obstacles:
            centre = np.array([x0 + x1, y0 + y1]) / 2
            edges = centre + polygon_edges(np.array([x1 - x0, y1 - y0]) / 2, 8)
            edges_px = self._project_ideal(np.column_stack([edges, np.zeros(len(edges))]))
            fill_polygons(canvas, edges_px[None], sc.obstacle_level)
        corners = sc.corner_tag_positions()
        quads = self._tag_outlines(
            np.array(list(corners.values())), np.zeros(4), sc.corner_tag_size_mm, 0.0
        )
        self._draw_tags(canvas, np.array(list(corners)), self._project_ideal(quads))

    def render_ideal(self, state: RobotPoses) -> np.ndarray:
        """The scene through a perfect lens on the padded canvas, float32 grey levels."""
        pad = self._pad
        canvas = np.full(
            (self.camera.height_px + 2 * pad, self.camera.width_px + 2 * pad),
            float(self.scene.outside_level),
            np.float32,
        )
        self._draw_arena(canvas)
        if len(state.tag_ids):
            outlines = self._project_ideal(self._robot_outlines(state))
            self._draw_robots(canvas, state.tag_ids, outlines)
        return canvas

    # ---- frames -------------------------------------------------------------------------
    @cached_property
    def _backdrop(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The empty arena: its ideal canvas, a working copy robots are drawn on, its frame."""
        empty = self.render_ideal(_EMPTY)
        exposed = quantise(self.sensor.expose(empty, self.sensor.frame_box))
        return empty, empty.copy(), exposed

    @cached_property
    def _colour_backdrop(self) -> np.ndarray:
        """The empty arena's colour frame (BGR, white-balanced, noiseless), made once."""
        return _balanced(self._backdrop[2], self.imaging.white_balance[::-1])

    def render(self, state: RobotPoses, frame_index: int = 0) -> np.ndarray:
        """One frame of the world state: grey (H x W uint8), or with ``imaging.colour`` colour
        (H x W x 3 BGR) with the LEDs' glow; noise seeded by (seed, index).

        Only the patches around the robots are drawn and exposed; the rest is the empty
        arena's frame (grey or colour), made once.
        """
        if self.imaging.colour:
            return self._render_colour(state, frame_index)
        image = self._render_grey(state)
        self.sensor.add_noise(image, self.seed, frame_index)
        return image

    def _render_grey(self, state: RobotPoses) -> np.ndarray:
        """The noiseless grey frame of a world state (the fast path of ``render``)."""
        image = self._backdrop[2].copy()
        for (x0, y0, x1, y1), patch in self._robot_patches(state):
            image[y0:y1, x0:x1] = patch
        return image

    def _robot_patches(self, state: RobotPoses) -> list[tuple[list[int], np.ndarray]]:
        """The exposed grey patches (box x0, y0, x1, y1 and its pixels) around the robots, to
        be pasted over the empty arena's frame in order."""
        _check_state(state, len(self._dictionary.bytesList), self.scene.family)
        if not len(state.tag_ids):
            return []
        empty, work, image = self._backdrop
        outlines = self._robot_outlines(state)
        ideal_px = self._project_ideal(outlines)
        lens = self.sensor.lens_map is not None  # else sensor and ideal pixels coincide
        sensor_px = self.project(outlines).reshape(ideal_px.shape) if lens else ideal_px
        drawn = polygon_boxes(ideal_px, work.shape, 2).tolist()
        margin = DIRTY_MARGIN_PX + self.sensor.blur_radius
        changed = polygon_boxes(sensor_px, image.shape, margin).tolist()
        patches = []
        try:
            self._draw_robots(work, state.tag_ids, ideal_px)
            for box in changed:
                x0, y0, x1, y1 = box
                if x0 < x1 and y0 < y1:
                    patches.append((box, quantise(self.sensor.expose(work, box))))
        finally:
            for x0, y0, x1, y1 in drawn:
                work[y0:y1, x0:x1] = empty[y0:y1, x0:x1]
        return patches

    def _render_colour(self, state: RobotPoses, frame_index: int) -> np.ndarray:
        """The colour frame (BGR): the white-balanced grey frame, the LEDs' glow, then each
        channel's own noise; the robots' patches balanced alone over the colour backdrop."""
        balance = self.imaging.white_balance[::-1]  # r, g, b -> b, g, r
        image = self._colour_backdrop.copy()
        for (x0, y0, x1, y1), patch in self._robot_patches(state):
            image[y0:y1, x0:x1] = _balanced(patch, balance)
        if state.led is not None and len(state.tag_ids):
            centres, sigma, energy = self.led_glows(state)
            add_glows(image, centres, sigma, energy * np.asarray(balance)[None, :])
        if self.imaging.noise_sigma == 0:
            return image
        channels = list(cv2.split(image))
        for c, channel in enumerate(channels):
            self.sensor.add_noise(channel, self.seed, 3 * frame_index + c)
        return cv2.merge(channels)

    def led_points_mm(self, state: RobotPoses) -> np.ndarray:
        """Where each robot's LED sits (robots, 3) in arena mm: on top of the body."""
        forward, left = self.scene.led_offset_mm
        theta = np.asarray(state.theta_rad, np.float64)
        x = np.asarray(state.x_mm, np.float64) + forward * np.cos(theta) - left * np.sin(theta)
        y = np.asarray(state.y_mm, np.float64) + forward * np.sin(theta) + left * np.cos(theta)
        return np.column_stack([x, y, np.full(len(x), self.scene.tag_height_mm)])

    def led_glows(self, state: RobotPoses) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each LED's spot on the sensor: centre (robots, 2) px, sigma (robots,) px and energy
        (robots, 3: b, g, r) grey levels x px^2, before white balance."""
        sc = self.scene
        points = self.led_points_mm(state)
        centres = self.project(points)
        depth = (points @ self.rotation.T + self.translation)[:, 2]
        px_per_mm = self.camera_matrix[0, 0] / depth
        sigma = np.hypot(sc.led_spot_mm * px_per_mm, self.imaging.blur_sigma_px)
        levels = np.clip(np.asarray(state.led, np.float64).reshape(-1, 3), 0, 3)[:, ::-1]
        energy = levels * (sc.led_level_energy * sc.floor_level) * (px_per_mm**2)[:, None]
        gain = self.sensor.gain
        if gain is not None:
            col = np.clip(np.rint(centres[:, 0]), 0, self.camera.width_px - 1).astype(int)
            row = np.clip(np.rint(centres[:, 1]), 0, self.camera.height_px - 1).astype(int)
            energy = energy * gain[row, col][:, None]
        return centres, sigma, energy

    def render_reference(self, state: RobotPoses, frame_index: int = 0) -> np.ndarray:
        """The same frame as ``render``, drawn and exposed whole: the slow reference."""
        _check_state(state, len(self._dictionary.bytesList), self.scene.family)
        return self.expose(self.render_ideal(state), frame_index)

    def render_board(
        self, texture: np.ndarray, corners_mm: np.ndarray, frame_index: int = 0
    ) -> np.ndarray:
        """A frame of the empty arena with a flat board (a uint8 picture) held in view.

        ``corners_mm`` (4, 3) are the board's top-left, top-right, bottom-right and
        bottom-left corners in arena mm; used to film a ChArUco board for intrinsics. The
        picture's border should be white (the board's own margin).
        """
        corners = np.asarray(corners_mm, dtype=np.float64).reshape(4, 3)
        canvas = self.render_ideal(_EMPTY)
        paste_picture(canvas, texture, self._project_ideal(corners))
        return self.expose(canvas, frame_index)

    def expose(self, ideal: np.ndarray, frame_index: int) -> np.ndarray:
        """The sensor's whole frame (uint8) of an ideal canvas (``render_ideal``, perhaps
        drawn on further): lens, blur, light, noise, 8-bit."""
        image = quantise(self.sensor.expose(ideal, self.sensor.frame_box))
        self.sensor.add_noise(image, self.seed, frame_index)
        return image

    def frames(
        self, states: Iterable[tuple[float, RobotPoses]], start_index: int = 0
    ) -> Iterator[CameraFrame]:
        """Render a stream of (t_s, state) pairs as frames, lazily, one per state."""
        for index, (t_s, state) in enumerate(states, start=start_index):
            yield CameraFrame(self.render(state, index), float(t_s), index)


def _balanced(grey: np.ndarray, balance) -> np.ndarray:
    """A grey uint8 image as B, G, R channels (H x W x 3), each scaled by its gain."""
    channels = [grey if gain == 1 else cv2.convertScaleAbs(grey, alpha=gain) for gain in balance]
    return cv2.merge(channels)


def _tag_sides(state: RobotPoses, scene: ArenaScene):
    """Each robot's tag side (mm): the state's own, or the scene's for every robot."""
    if state.tag_size_mm is None:
        return scene.tag_size_mm
    return np.asarray(state.tag_size_mm, np.float64)


_EMPTY = RobotPoses(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, np.int64))


def _check_state(state: RobotPoses, tag_count: int, family: str) -> None:
    """Every array of a world state has one entry per robot, and every tag id exists."""
    sizes = {len(np.atleast_1d(a)) for a in (state.x_mm, state.y_mm, state.theta_rad)}
    sizes.add(len(state.tag_ids))
    if state.tag_size_mm is not None:
        sizes.add(len(np.atleast_1d(state.tag_size_mm)))
        if not np.all(np.asarray(state.tag_size_mm) > 0):
            raise CameraRenderError("every tag size of a world state must be > 0 mm")
    if len(sizes) != 1:
        raise CameraRenderError(
            f"world state arrays differ in length (x, y, theta, tag ids, tag sizes): {sorted(sizes)}"
        )
    ids = np.asarray(state.tag_ids)
    bad = ids[(ids < 0) | (ids >= tag_count)]
    if len(bad):
        raise CameraRenderError(
            f"tag id {int(bad[0])} does not exist in {family} (ids 0 to {tag_count - 1})"
        )

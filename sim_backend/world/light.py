"""Light fields over the arena and the robots' integer light readings (get_ambientlight()).

Fields are in light units over arena millimetres. Built-in fields (parabolic well, modified
Rastrigin, image light map, moving and appearing events, Rosenbrock's valley) evaluate inside
compiled kernels, at a time in seconds for the events; any Python callable
``f(x_mm, y_mm) -> light`` works too, evaluated with numpy on whole (runs, robots) arrays.
A field's ``image`` is its table: a light map's pixels, one row per event
(``EVENT_COLUMNS``, then the path's points), or Rosenbrock's a, b, unit_mm, gain.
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
PARABOLIC, RASTRIGIN, IMAGE, CALLABLE, EVENTS, ROSENBROCK = 0, 1, 2, 3, 4, 5
FIELD_CODES = {
    "parabolic": PARABOLIC,
    "rastrigin": RASTRIGIN,
    "image": IMAGE,
    "moving": EVENTS,
    "events": EVENTS,
    "rosenbrock": ROSENBROCK,
}
TIMED_KINDS = ("moving", "events")  # fields that change with time
# An event's row: when it appears and dies (s), speed (mm/s), closed path (1/0), points,
# path length (mm, closed or open), then x, y of each point.
E_APPEAR, E_DIE, E_SPEED, E_LOOP, E_POINTS, E_LENGTH = range(6)
EVENT_COLUMNS = 6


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

    @property
    def timed(self) -> bool:
        """Whether the field changes with time (moving or appearing events)."""
        return self.function is None and self.kind in TIMED_KINDS

    def event_positions(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Every event's centre (events, 2) mm at ``t_s`` and whether it is active (events,)."""
        if not self.timed:
            return np.zeros((0, 2)), np.zeros(0, bool)
        out = np.empty((self.image.shape[0], 3))
        _event_table(self.image, float(t_s), out)
        return out[:, :2], out[:, 2] > 0

    def minima(self, t_s: float = 0.0) -> np.ndarray:
        """The field's minima (mm) at ``t_s``, global first: the active events' centres (none
        when none is active), Rosenbrock's (a, a^2) x unit, else the arena's centre."""
        if self.timed:
            centres, active = self.event_positions(t_s)
            return centres[active]
        if self.function is None and self.kind == "rosenbrock":
            a, unit = self.image[0, 0], self.image[0, 2]
            return np.array([[a * unit, a * a * unit]])
        return np.zeros((1, 2))

    def values(self, x: np.ndarray, y: np.ndarray, t_s: float = 0.0) -> np.ndarray:
        """The true (real-valued) field at arena positions in mm at ``t_s`` seconds (only
        events change with time); ``x`` and ``y`` broadcast."""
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
            float(t_s),
            out.reshape(-1),
        )
        return out


def event_table(events, width_mm: float, height_mm: float) -> np.ndarray:
    """The kernels' table of events (objects with path_mm, speed_mm_s, loop, appear_s, die_s):
    one row per event, padded with zeros."""
    if not events:
        raise FieldError("a moving or events field needs at least one event")
    points = max(len(e.path_mm) for e in events)
    table = np.zeros((len(events), EVENT_COLUMNS + 2 * points))
    for k, e in enumerate(events):
        path = np.asarray(e.path_mm, dtype=float).reshape(-1, 2)
        closed = np.vstack([path, path[:1]]) if e.loop else path
        table[k, E_APPEAR] = e.appear_s
        table[k, E_DIE] = np.inf if e.die_s is None else e.die_s
        table[k, E_SPEED] = e.speed_mm_s
        table[k, E_LOOP] = float(e.loop)
        table[k, E_POINTS] = len(path)
        table[k, E_LENGTH] = float(np.hypot(*np.diff(closed, axis=0).T).sum())
        table[k, EVENT_COLUMNS : EVENT_COLUMNS + path.size] = path.ravel()
    return table


def events_field(events, arena_mm: tuple[float, float], kind: str = "events") -> LightField:
    """A field of wells that move, appear and die (``kind`` "moving" or "events")."""
    return LightField(kind=kind, image=event_table(events, *arena_mm), arena_mm=arena_mm)


def rosenbrock_field(a: float, b: float, unit_mm: float, gain: float, arena_mm) -> LightField:
    """Rosenbrock's valley: gain x ((a - u)^2 + b (v - u^2)^2), u, v = x, y / unit_mm."""
    return LightField(
        kind="rosenbrock", image=np.array([[a, b, unit_mm, gain]], dtype=float), arena_mm=arena_mm
    )


def image_field(
    image: np.ndarray, arena_mm: tuple[float, float], scale: float = 1023.0 / 255.0
) -> LightField:
    """A grey-scale light map (row 0 at the top, +y) stretched over the arena, times ``scale``."""
    data = np.asarray(image, dtype=float)
    if data.ndim != 2 or min(data.shape) < 1:
        raise FieldError(f"a light map must be a 2-D grey-scale image, got shape {data.shape}")
    return LightField(kind="image", image=np.ascontiguousarray(data * scale), arena_mm=arena_mm)


@numba.njit(**NO_REFCOUNT)
def event_centre(table, e, t):
    """Event ``e``'s centre (x, y mm) at ``t`` s and whether it is active then (1.0 or 0.0)."""
    active = 1.0 if table[e, E_APPEAR] <= t < table[e, E_DIE] else 0.0
    points = int(table[e, E_POINTS])
    length = table[e, E_LENGTH]
    x = table[e, EVENT_COLUMNS]
    y = table[e, EVENT_COLUMNS + 1]
    travel = table[e, E_SPEED] * max(t - table[e, E_APPEAR], 0.0)
    if points < 2 or length <= 0.0 or travel <= 0.0:
        return x, y, active
    closed = table[e, E_LOOP] != 0.0
    travel = travel % length if closed else min(travel, length)
    segments = points if closed else points - 1
    for k in range(segments):
        n = (k + 1) % points
        nx = table[e, EVENT_COLUMNS + 2 * n]
        ny = table[e, EVENT_COLUMNS + 2 * n + 1]
        step = math.hypot(nx - x, ny - y)
        if travel <= step and step > 0.0:
            w = travel / step
            return x + w * (nx - x), y + w * (ny - y), active
        travel -= step
        x, y = nx, ny
    return x, y, active


@numba.njit(cache=True, error_model="numpy")
def _event_table(table, t, out):
    """Every event's centre and activity at ``t`` into ``out`` (events, 3)."""
    for e in range(table.shape[0]):
        out[e, 0], out[e, 1], out[e, 2] = event_centre(table, e, t)


@numba.njit(**NO_REFCOUNT)
def events_at(table, x, y, t):
    """The lowest active well, (d^2) / 1000 at d mm from its centre, or LIGHT_MAX if none."""
    value = float(LIGHT_MAX)
    for e in range(table.shape[0]):
        cx, cy, active = event_centre(table, e, t)
        if active > 0.0:
            value = min(value, ((x - cx) ** 2 + (y - cy) ** 2) / 1000.0)
    return value


@numba.njit(**NO_REFCOUNT)
def field_at(code, image, width, height, x, y, t):
    """The field value at one point at ``t`` s; ``code`` selects parabolic, Rastrigin, image,
    events or Rosenbrock (``image`` is the field's table)."""
    if code == EVENTS:
        return events_at(image, x, y, t)
    if code == ROSENBROCK:
        u = x / image[0, 2]
        v = y / image[0, 2]
        return image[0, 3] * ((image[0, 0] - u) ** 2 + image[0, 1] * (v - u * u) ** 2)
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
def _field_many(code, image, width, height, xs, ys, t, out):
    """field_at over flat arrays at ``t`` s."""
    for i in range(xs.size):
        out[i] = field_at(code, image, width, height, xs[i], ys[i], t)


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

"""The study's fitness functions (minimised, optimum value 0) and their two search settings.

Functions take positions shaped (..., d) in the function's own units and return (...).
A ``Problem`` couples a function with a search box in the setting's units (standard units or
arena millimetres) and the per-axis scale that maps a search position to function units.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numba
import numpy as np

FunctionName = Literal["sphere", "rastrigin", "rosenbrock"]
SettingName = Literal["standard", "arena"]
FUNCTION_NAMES: tuple[FunctionName, ...] = ("sphere", "rastrigin", "rosenbrock")

# The thesis whiteboard, arena millimetres (centred at the origin).
ARENA_HALF_WIDTH_MM = 556.9
ARENA_HALF_HEIGHT_MM = 444.5
KILOBOT_RADIUS_MM = 16.5
KILOBOT_DIAMETER_MM = 33.0
COMMUNICATION_RADIUS_MM = 70.0


FUNCTION_CODES: dict[str, int] = {name: code for code, name in enumerate(FUNCTION_NAMES)}


@numba.njit(cache=True, inline="always", error_model="numpy")
def fitness_point(code: int, points: np.ndarray, i: int, scale: np.ndarray, phase: float) -> float:
    """f(points[i] / scale) for a function code (0 sphere, 1 rastrigin, 2 rosenbrock).

    Takes the whole (n, d) array and a row index, so compiled loops need no row views.
    """
    dims = points.shape[1]
    total = 0.0
    if code == 0:
        for k in range(dims):
            u = points[i, k] / scale[k]
            total += u * u
    elif code == 1:
        total = 10.0 * dims
        for k in range(dims):
            u = points[i, k] / scale[k]
            total += u * u - 10.0 * np.cos(2.0 * np.pi * phase * u)
    else:
        for k in range(dims - 1):
            u, u_next = points[i, k] / scale[k], points[i, k + 1] / scale[k + 1]
            total += 100.0 * (u_next - u * u) ** 2 + (u - 1.0) ** 2
    return total


@numba.njit(cache=True, error_model="numpy")
def _fitness_rows(code: int, x: np.ndarray, scale: np.ndarray, phase: float) -> np.ndarray:
    """fitness_point over the rows of an (n, d) array."""
    out = np.empty(x.shape[0])
    for row in range(x.shape[0]):
        out[row] = fitness_point(code, x, row, scale, phase)
    return out


def fitness(
    function: FunctionName, x: np.ndarray, scale: np.ndarray | None = None, phase: float = 1.0
) -> np.ndarray:
    """f(x / scale) at positions shaped (..., d); returns (...)."""
    x = np.asarray(x, dtype=float)
    dims = x.shape[-1]
    scale = np.ones(dims) if scale is None else np.broadcast_to(np.asarray(scale, float), (dims,))
    rows = np.ascontiguousarray(x.reshape(-1, dims))
    values = _fitness_rows(FUNCTION_CODES[function], rows, np.ascontiguousarray(scale), phase)
    return values.reshape(x.shape[:-1])


def sphere(x: np.ndarray) -> np.ndarray:
    """Sphere: sum of squares; optimum 0 at the origin."""
    return fitness("sphere", x)


def rastrigin(x: np.ndarray, phase: float = 1.0) -> np.ndarray:
    """Rastrigin with phase factor ``phase`` (standard 1): 10 d + sum(x^2 - 10 cos(2 pi p x))."""
    return fitness("rastrigin", x, phase=phase)


def rosenbrock(x: np.ndarray) -> np.ndarray:
    """Rosenbrock: sum 100 (x_{j+1} - x_j^2)^2 + (x_j - 1)^2; optimum 0 at (1, .., 1)."""
    return fitness("rosenbrock", x)


@dataclass(frozen=True)
class Problem:
    """A fitness function on a search box, with the scale from search units to function units."""

    function: FunctionName
    setting: SettingName
    lower: np.ndarray  # (d,) search-space lower bound
    upper: np.ndarray  # (d,) search-space upper bound
    scale: np.ndarray  # (d,) search units per function unit
    phase: float  # Rastrigin phase factor p (unused by the others)
    radius: float  # neighbourhood radius in search units
    success_radii: tuple[float, float]  # tolerance radii (radius-like, diameter-like), search units

    @property
    def dims(self) -> int:
        """Number of search dimensions."""
        return int(self.lower.shape[0])

    @property
    def optimum(self) -> np.ndarray:
        """Position of the global optimum in search units."""
        unit_optimum = np.ones(self.dims) if self.function == "rosenbrock" else np.zeros(self.dims)
        return unit_optimum * self.scale

    @property
    def code(self) -> int:
        """The function's code for the compiled kernels."""
        return FUNCTION_CODES[self.function]

    def evaluate(self, x: np.ndarray) -> np.ndarray:
        """True (noise-free) fitness at search positions shaped (..., d)."""
        return fitness(self.function, x, self.scale, self.phase)


def make_problem(
    function: FunctionName,
    setting: SettingName,
    dims: int = 2,
    scale_mm: float | None = None,
    phase: float | None = None,
) -> Problem:
    """The study's problem for a function in a setting (boxes, scales and radii of the spec).

    In the arena setting the box is the whiteboard in mm and each function is evaluated at
    (x / s); the default scale is 100 mm per unit and Rastrigin's phase is 1/4 there.
    ``dims`` other than 2 is allowed in the standard setting only (the arena is a plane).
    """
    if dims < 2 and function == "rosenbrock":
        raise ValueError("rosenbrock needs at least 2 dimensions")
    if dims < 1:
        raise ValueError(f"dims must be at least 1, got {dims}")
    if setting == "standard":
        half = 2.048 if function == "rosenbrock" else 5.12
        lower, upper = np.full(dims, -half), np.full(dims, half)
        scale = np.ones(dims)
        radius = 1.0
        units_per_mm = 1.0 / 100.0  # success tolerances: one body at the arena's 100 mm per unit
        success = (KILOBOT_RADIUS_MM * units_per_mm, KILOBOT_DIAMETER_MM * units_per_mm)
        default_phase = 1.0
    else:
        if dims != 2:
            raise ValueError(f"the arena setting is 2-dimensional, got dims={dims}")
        upper = np.array([ARENA_HALF_WIDTH_MM, ARENA_HALF_HEIGHT_MM])
        lower = -upper
        scale = np.full(2, 100.0 if scale_mm is None else float(scale_mm))
        radius = COMMUNICATION_RADIUS_MM
        success = (KILOBOT_RADIUS_MM, KILOBOT_DIAMETER_MM)
        default_phase = 0.25
    return Problem(
        function=function,
        setting=setting,
        lower=lower,
        upper=upper,
        scale=scale,
        phase=default_phase if phase is None else float(phase),
        radius=radius,
        success_radii=success,
    )


def rastrigin_axis_minima(phase: float, half_range: float) -> tuple[np.ndarray, np.ndarray]:
    """Local minima and maxima of one Rastrigin axis within [-half_range, half_range] (function units).

    Found on a fine grid and refined by bisection on the derivative, so the ring structure
    (basin boundaries, ring radii, fitness gaps) follows from the formula, not from constants.
    """

    def slope(u: np.ndarray) -> np.ndarray:
        return 2.0 * u + 20.0 * np.pi * phase * np.sin(2.0 * np.pi * phase * u)

    grid = np.linspace(-half_range, half_range, 200_000)  # even: 0 is not a grid point
    s = slope(grid)
    sign_change = np.nonzero(np.sign(s[:-1]) != np.sign(s[1:]))[0]
    lo, hi = grid[sign_change].copy(), grid[sign_change + 1].copy()
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        left_sign = np.sign(slope(lo))
        same = np.sign(slope(mid)) == left_sign
        lo = np.where(same, mid, lo)
        hi = np.where(same, hi, mid)
    roots = 0.5 * (lo + hi)
    rising = slope(roots - 1e-6) < 0  # slope goes - to +: a minimum
    return np.sort(roots[rising]), np.sort(roots[~rising])

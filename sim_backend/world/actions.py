"""Checking what a user's controller hands the world: Action arrays and tick counts.

The world copies an Action into fixed-width integer arrays (motors and message bytes uint8,
state int8); numpy would wrap or truncate a value that does not fit (-1.7 becomes 255), so
every field is checked for its shape and for integer values in its range first, and a wrong
one is a WorldRunError naming the controller, the field and the first bad element.
"""

from __future__ import annotations

import numbers

import numpy as np

from ohc_protocol.messages import DATA_BYTES
from sim_backend.controllers.interface import Action
from sim_backend.world.errors import WorldRunError

# Field -> (trailing shape after (runs, robots), lowest value, highest value, what it holds).
ACTION_FIELDS: dict[str, tuple[tuple[int, ...], int, int, str]] = {
    "motors": ((2,), 0, 255, "motor values"),
    "message": ((DATA_BYTES,), 0, 255, "message bytes"),
    "message_type": ((), 0, 255, "message types"),
    "transmit": ((), 0, 1, "transmit flags (bool)"),
    "state": ((), -128, 127, "states (int8)"),
}


def check_ticks(ticks: object, where: str = "World.run") -> int:
    """``ticks`` as an int, refusing anything but a non-negative integer (bools included)."""
    if isinstance(ticks, bool | np.bool_) or not isinstance(ticks, numbers.Integral):
        raise WorldRunError(f"{where}: ticks must be a non-negative integer, got {ticks!r}")
    if ticks < 0:
        raise WorldRunError(f"{where}: ticks must be a non-negative integer, got {int(ticks)}")
    return int(ticks)


def check_action(action: object, controller: str, runs: int, robots: int) -> None:
    """Refuse an Action whose fields have the wrong shape, type or values (see ACTION_FIELDS)."""
    if not isinstance(action, Action):
        raise WorldRunError(
            f"controller {controller!r}: step returned {type(action).__name__}, not an Action"
        )
    for name, (tail, low, high, what) in ACTION_FIELDS.items():
        _check_field(
            f"controller {controller!r}: Action.{name}",
            getattr(action, name),
            (runs, robots, *tail),
            low,
            high,
            what,
        )


def _check_field(
    label: str, value: object, shape: tuple[int, ...], low: int, high: int, what: str
) -> None:
    """One field: its shape, a numeric dtype, and integer values in low..high."""
    array = np.asarray(value)
    if array.shape != shape:
        raise WorldRunError(f"{label} has shape {array.shape}, expected {shape}")
    if array.dtype.kind not in "biuf":
        raise WorldRunError(f"{label} must hold {what} as numbers, got dtype {array.dtype}")
    if array.dtype.kind == "b" or array.size == 0:
        return
    if (
        array.dtype.kind in "iu"
        and low <= np.iinfo(array.dtype).min <= np.iinfo(array.dtype).max <= high
    ):
        return  # every value of the dtype fits (uint8 motors, int8 state)
    bad = (array < low) | (array > high)
    if array.dtype.kind == "f":
        bad |= ~np.isfinite(array) | (array != np.trunc(array))
    if bad.any():
        index = tuple(int(k) for k in np.argwhere(bad)[0])
        raise WorldRunError(
            f"{label}{list(index)} is {array[index].item()!r}: {what} are integers in {low}..{high}"
        )

"""A program's states as its LED shows them: kilolib colours named ``"RGB(r,g,b)"`` (each
level 0..3) mapped to the program's state names, and the state codes the camera's LED
readings give through such a mapping (-1: no state, for a colour the mapping does not name
or a reading less sure than ``MIN_LED_CONFIDENCE``)."""

from __future__ import annotations

import re
from collections.abc import Mapping

import numpy as np

COLOURS = 64  # kilolib's RGB codes r | g << 2 | b << 4, each channel 0..3
NO_STATE = -1  # the state code of a robot whose LED names no state
MIN_LED_CONFIDENCE = 0.5  # a camera reading less sure than this names no state
_COLOUR = re.compile(r"^RGB\(\s*([0-3])\s*,\s*([0-3])\s*,\s*([0-3])\s*\)$")

# firmware/lib/pvm_family.c: the colour each search state of the thesis programs shows.
PVM_FAMILY_LED_STATES = {
    "RGB(0,1,0)": "forward",
    "RGB(0,0,1)": "turn",
    "RGB(1,0,1)": "turn-around",
    "RGB(1,0,0)": "collision-wait",
    "RGB(1,1,1)": "success",
}


def rgb(r: int, g: int, b: int) -> int:
    """kilolib's RGB(r, g, b) colour code."""
    return (r & 3) | (g & 3) << 2 | (b & 3) << 4


def colour_code(text: str) -> int:
    """The RGB code of a colour written ``"RGB(r,g,b)"`` (levels 0..3); ValueError otherwise."""
    match = _COLOUR.match(str(text).strip())
    if match is None:
        raise ValueError(f"{text!r} is not a kilolib colour RGB(r,g,b) with levels 0..3")
    return rgb(*(int(level) for level in match.groups()))


def led_state_codes(led_states: Mapping[str, str]) -> dict[int, str]:
    """``led_states`` by RGB code; a bad colour or a colour given twice is a ValueError."""
    codes: dict[int, str] = {}
    for text, name in led_states.items():
        code = colour_code(text)
        if code in codes:
            raise ValueError(f"{text!r} is a colour given twice")
        codes[code] = name
    return codes


def check_led_states(led_states: Mapping[str, str], state_names: tuple[str, ...]) -> None:
    """Refuse colours that are not kilolib's or names that are not among ``state_names``."""
    led_state_codes(led_states)
    unknown = sorted({name for name in led_states.values()} - set(state_names))
    if unknown:
        raise ValueError(
            f"state {unknown[0]!r} is not one of the program's states ({', '.join(state_names)})"
        )


def state_table(led_states: Mapping[str, str], state_names: tuple[str, ...]) -> np.ndarray:
    """(64,) int8: the state code each RGB code shows, -1 where the colour names none."""
    table = np.full(COLOURS, NO_STATE, np.int8)
    for code, name in led_state_codes(led_states).items():
        table[code] = state_names.index(name)
    return table


def state_levels(led_states: Mapping[str, str], state_names: tuple[str, ...]) -> np.ndarray:
    """(states + 1, 3) uint8: the r, g, b levels each state code shows (the last row, which
    code -1 indexes, is off), so a stand-in of the program shows its state as the C does."""
    levels = np.zeros((len(state_names) + 1, 3), np.uint8)
    for code, name in led_state_codes(led_states).items():
        levels[state_names.index(name)] = (code & 3, code >> 2 & 3, code >> 4 & 3)
    return levels


def states_from_leds(
    led: np.ndarray, confidence: np.ndarray, table: np.ndarray, min_confidence=MIN_LED_CONFIDENCE
) -> np.ndarray:
    """The state codes the camera's readings ``led`` (RGB codes) with their ``confidence``
    (NaN: not read) give through ``table`` (``state_table``); -1 where they give none."""
    codes = table[np.asarray(led, np.int64) % COLOURS]
    sure = np.nan_to_num(np.asarray(confidence, np.float64), nan=-1.0) >= min_confidence
    return np.where(sure, codes, NO_STATE).astype(np.int8)

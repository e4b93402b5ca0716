"""The factory contents of a virtual swarm's EEPROMs, over kilolib's EEPROM map.

The map (addresses, IR table layout, size) has its home in ``ohc_protocol.kilolib``; the short
names here are bound from it.
"""

from __future__ import annotations

import numpy as np

from ohc_protocol import kilolib

# kilolib's EEPROM map, bound from ohc_protocol.kilolib.
EEPROM_SIZE = kilolib.EEPROM_SIZE
OSCCAL = kilolib.EEPROM_OSCCAL
TURN_LEFT = kilolib.EEPROM_TURN_LEFT
TURN_RIGHT = kilolib.EEPROM_TURN_RIGHT
STRAIGHT_LEFT = kilolib.EEPROM_STRAIGHT_LEFT
STRAIGHT_RIGHT = kilolib.EEPROM_STRAIGHT_RIGHT
IR_LOW = kilolib.EEPROM_IR_LOW_GAIN
IR_HIGH = kilolib.EEPROM_IR_HIGH_GAIN
TX_MASK = kilolib.EEPROM_TX_MASK
UID = kilolib.EEPROM_UID
IR_TABLE_ENTRIES = kilolib.EEPROM_IR_TABLE_ENTRIES

MOTOR_ADDRESSES = kilolib.EEPROM_MOTOR_ADDRESSES


def factory_eeproms(uids: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """EEPROM images (robots, 1024) uint8 as a calibrated swarm leaves the factory rig.

    Motor values are drawn in the ranges the spec gives (turning 60..75, straight 2..10
    lower); the IR tables are strictly decreasing readings (ADC counts, entry i = 5*i mm)
    with a per-robot gain. They are plausible, not measured values.
    """
    uids = np.asarray(uids, dtype=np.uint16)
    n = uids.size
    image = np.full((n, EEPROM_SIZE), kilolib.EEPROM_ERASED, dtype=np.uint8)
    turn = rng.integers(60, 76, size=(n, 2))
    straight = turn - rng.integers(2, 11, size=(n, 2))
    image[:, TURN_LEFT] = turn[:, 0]
    image[:, TURN_RIGHT] = turn[:, 1]
    image[:, STRAIGHT_LEFT] = straight[:, 0]
    image[:, STRAIGHT_RIGHT] = straight[:, 1]
    image[:, UID] = uids & 0xFF
    image[:, UID + 1] = uids >> 8
    image[:, TX_MASK] = 0x01
    steps = np.arange(IR_TABLE_ENTRIES)
    gain = rng.uniform(0.9, 1.1, size=(n, 1))
    high = np.round(1000.0 * gain * 0.84**steps).astype(np.uint16)
    low = np.round(700.0 * gain * 0.80**steps + 20.0).astype(np.uint16)
    write_table(image, IR_HIGH, high)
    write_table(image, IR_LOW, low)
    return image


def write_table(image: np.ndarray, address: int, table: np.ndarray) -> None:
    """Store (robots, 14) u16 readings big-endian at ``address`` of every EEPROM image."""
    span = slice(address, address + 2 * IR_TABLE_ENTRIES)
    image[:, span] = table.astype(">u2").view(np.uint8).reshape(image.shape[0], -1)


def read_table(image: np.ndarray, address: int) -> np.ndarray:
    """The (robots, 14) u16 table stored big-endian at ``address``."""
    raw = np.ascontiguousarray(image[:, address : address + 2 * IR_TABLE_ENTRIES])
    return raw.view(">u2").astype(np.uint16)


def read_uid(image: np.ndarray) -> np.ndarray:
    """The uid (robots,) stored little-endian at 0xB0."""
    return image[:, UID].astype(np.uint16) | (image[:, UID + 1].astype(np.uint16) << 8)

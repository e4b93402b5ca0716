"""The robots' EEPROM map (kilolib) and the factory contents of a virtual swarm's EEPROMs.

Addresses from kilobot-facts.md: 0x01 OSCCAL, 0x05 turn_left, 0x09 turn_right,
0x0C straight_left, 0x14 straight_right, 0x20..0x3B low-gain IR table and 0x50..0x6B
high-gain IR table (14 x u16 big-endian), 0x90 IR transmit mask, 0xB0..0xB1 uid (little-endian).
The ATmega328P has 1 KiB of EEPROM; unwritten bytes read 0xFF.
"""

from __future__ import annotations

import numpy as np

EEPROM_SIZE = 1024
OSCCAL = 0x01
TURN_LEFT = 0x05
TURN_RIGHT = 0x09
STRAIGHT_LEFT = 0x0C
STRAIGHT_RIGHT = 0x14
IR_LOW = 0x20
IR_HIGH = 0x50
TX_MASK = 0x90
UID = 0xB0
IR_TABLE_ENTRIES = 14

MOTOR_ADDRESSES = {
    "turn_left": TURN_LEFT,
    "turn_right": TURN_RIGHT,
    "straight_left": STRAIGHT_LEFT,
    "straight_right": STRAIGHT_RIGHT,
}


def factory_eeproms(uids: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """EEPROM images (robots, 1024) uint8 as a calibrated swarm leaves the factory rig.

    Motor values are drawn in the ranges the spec gives (turning 60..75, straight 2..10
    lower); the IR tables are strictly decreasing readings (ADC counts, entry i = 5*i mm)
    with a per-robot gain. They are plausible, not measured values.
    """
    uids = np.asarray(uids, dtype=np.uint16)
    n = uids.size
    image = np.full((n, EEPROM_SIZE), 0xFF, dtype=np.uint8)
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

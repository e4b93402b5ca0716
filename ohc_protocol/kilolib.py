"""Facts of kilolib (the robots' library) that have no better home in this package.

Message types live in ``messages`` (MessageType), packet types in ``packets`` (PacketType) and
the CALIB modes in ``calib`` (CalibMode); here are the tick rate, the robot states and the
EEPROM map. The simulator and the tracker import them from here, so each has one home.
"""

from __future__ import annotations

from enum import IntEnum

# kilo_ticks per second: the library's constant (the hardware runs about 30.5).
TICKS_PER_SECOND = 31


class KiloState(IntEnum):
    """kilolib's ``kilo_state`` values."""

    SLEEPING = 0
    IDLE = 1
    BATTERY = 2
    SETUP = 3
    RUNNING = 4
    CHARGING = 5
    MOVING = 6


# The EEPROM map: every EEPROM_ name here is a #define of firmware/include/eeprom_map.h, the
# C programs' and the host runtime's copy (a test checks they are equal).
# The ATmega328P's EEPROM: 1 KiB, unwritten bytes read 0xFF.
EEPROM_SIZE = 1024
EEPROM_ERASED = 0xFF
# kilolib's EEPROM addresses (bytes). Motor values are one byte each; the IR tables are
# EEPROM_IR_TABLE_ENTRIES big-endian u16 readings; the uid is a little-endian u16.
EEPROM_OSCCAL = 0x01
EEPROM_TURN_LEFT = 0x05
EEPROM_TURN_RIGHT = 0x09
EEPROM_STRAIGHT_LEFT = 0x0C
EEPROM_STRAIGHT_RIGHT = 0x14
EEPROM_IR_LOW_GAIN = 0x20
EEPROM_IR_HIGH_GAIN = 0x50
EEPROM_IR_TABLE_ENTRIES = 14
EEPROM_TX_MASK = 0x90
EEPROM_UID = 0xB0

# The four motor values by the name CALIB and the calibration results use.
EEPROM_MOTOR_ADDRESSES = {
    "turn_left": EEPROM_TURN_LEFT,
    "turn_right": EEPROM_TURN_RIGHT,
    "straight_left": EEPROM_STRAIGHT_LEFT,
    "straight_right": EEPROM_STRAIGHT_RIGHT,
}

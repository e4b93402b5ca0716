"""Robot states: kilolib's kilo_state values plus the bootloader, as codes and names."""

from __future__ import annotations

SLEEPING = 0
IDLE = 1
BATTERY = 2
SETUP = 3
RUNNING = 4
CHARGING = 5
MOVING = 6
BOOTLOADER = 7

STATE_NAMES = (
    "SLEEPING",
    "IDLE",
    "BATTERY",
    "SETUP",
    "RUNNING",
    "CHARGING",
    "MOVING",
    "BOOTLOADER",
)

# Motion of a robot in MOVING (calibration tests, READUID).
MOVE_STOP = 0
MOVE_LEFT = 1
MOVE_RIGHT = 2
MOVE_STRAIGHT = 3

MOTION_NAMES = ("STOP", "LEFT", "RIGHT", "STRAIGHT")

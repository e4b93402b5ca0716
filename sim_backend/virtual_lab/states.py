"""Robot states: kilolib's kilo_state values (from ohc_protocol) plus the bootloader, as codes and names."""

from __future__ import annotations

from ohc_protocol.kilolib import KiloState

SLEEPING = int(KiloState.SLEEPING)
IDLE = int(KiloState.IDLE)
BATTERY = int(KiloState.BATTERY)
SETUP = int(KiloState.SETUP)
RUNNING = int(KiloState.RUNNING)
CHARGING = int(KiloState.CHARGING)
MOVING = int(KiloState.MOVING)
# Not a kilo_state: a robot running its bootloader instead of its program.
BOOTLOADER = max(KiloState) + 1

STATE_NAMES = (*(state.name for state in KiloState), "BOOTLOADER")

# Motion of a robot in MOVING (calibration tests, READUID).
MOVE_STOP = 0
MOVE_LEFT = 1
MOVE_RIGHT = 2
MOVE_STRAIGHT = 3

MOTION_NAMES = ("STOP", "LEFT", "RIGHT", "STRAIGHT")

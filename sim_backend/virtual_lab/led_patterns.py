"""What each robot's LED shows over a camera exposure: kilolib's patterns as duty cycles.

A robot's LED is a function of time: steady in most states, but IDLE flashes green
RGB(0,3,0) for 1 ms every 201 ms, the waiting bootloader blue RGB(0,0,3) for 5 ms every
1.005 s, and a sleeping robot white RGB(3,3,3) for 10 ms at each wake-up (kilolib,
``spec/kilobot-board.md``). ``exposed_levels`` gives each channel's level (0..3) averaged over
an exposure window, so a 1 ms flash in a 30 ms exposure shows as a tenth of its level.
Each robot's flashes keep their own phase (its program started at its own instant).
Not modelled: the red of a sleeper that heard a message, CHARGING's flash (robots sit off
the charger, as ``swarm.py`` says).
"""

from __future__ import annotations

import numpy as np

from . import states as s
from .swarm import LED_BLUE, LED_GREEN, Swarm

IDLE_FLASH_S, IDLE_PERIOD_S = 0.001, 0.201  # set_color, delay(1), off, delay(200)
BOOT_FLASH_S, BOOT_PERIOD_S = 0.005, 1.005  # the bootloader's blue blink while it waits
WAKE_FLASH_S = 0.010  # a sleeper's white flash when it wakes
WHITE = (3, 3, 3)
GOLDEN = 0.6180339887498949  # spreads the robots' phases over the period


def flash_share(t0: float, t1: float, period_s: float, flash_s: float, phase_s) -> np.ndarray:
    """Share of [t0, t1] during which a flash of ``flash_s`` every ``period_s`` (starting at
    ``phase_s``, per robot) is on; exact for any window length."""
    phase = np.asarray(phase_s, np.float64)

    def on_time(t):  # time on in [phase, t] (negative before the phase: same formula holds)
        u = t - phase
        cycles = np.floor(u / period_s)
        return cycles * flash_s + np.clip(u - cycles * period_s, 0.0, flash_s)

    return (on_time(t1) - on_time(t0)) / max(t1 - t0, 1e-12)


def exposed_levels(swarm: Swarm, t_end: float, exposure_s: float) -> np.ndarray:
    """Each robot's LED (robots, 3: r, g, b), levels 0..3 averaged over [t_end - exposure_s,
    t_end]; the states of the swarm are taken as held over the window."""
    t0, t1 = t_end - exposure_s, t_end
    steady = swarm.leds().astype(np.float64)
    state = swarm.state
    phase = np.arange(swarm.n) * GOLDEN
    levels = steady
    idle = state == s.IDLE
    levels[idle] = np.outer(
        flash_share(t0, t1, IDLE_PERIOD_S, IDLE_FLASH_S, phase[idle] * IDLE_PERIOD_S), LED_GREEN
    )
    waiting = (state == s.BOOTLOADER) & np.all(swarm.led == LED_BLUE, axis=1)
    levels[waiting] = np.outer(
        flash_share(t0, t1, BOOT_PERIOD_S, BOOT_FLASH_S, phase[waiting] * BOOT_PERIOD_S),
        LED_BLUE,
    )
    sleeping = state == s.SLEEPING
    if sleeping.any():
        # the wake-up under way (its listening window open), else the next one
        start, upcoming = swarm.window_start[sleeping], swarm.next_wake[sleeping]
        wake = np.where(np.isfinite(start), start, upcoming)
        lit = np.clip(np.minimum(t1, wake + WAKE_FLASH_S) - np.maximum(t0, wake), 0.0, None)
        levels[sleeping] = np.outer(lit / max(exposure_s, 1e-12), WHITE)
    return levels

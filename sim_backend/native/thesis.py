"""The thesis's four controllers and RW-PVM as C programs (firmware/pvm.c ...), run by the
host runtime.

The C programs follow sim_backend/controllers/pvm.py rule for rule; a PVMConfig's options
become their compile-time options, and the LED colours they show map back to the search
states, so a native run is read exactly like a vectorised one.
"""

from __future__ import annotations

from sim_backend.controllers.pvm import STATE_NAMES, SUCCEEDED, PVMConfig
from sim_backend.native.controller import NativeController
from sim_backend.programs.builds import FIRMWARE
from sim_backend.programs.led_states import (  # rgb: tests and programs spell colours by it
    PVM_FAMILY_LED_STATES,
    led_state_codes,
    rgb,  # noqa: F401
)

SOURCES = {
    "pvm": "pvm.c",
    "cpvm": "cpvm.c",
    "s-cpvm": "s_cpvm.c",
    "cs-cpvm": "cs_cpvm.c",
    "rw-pvm": "rw_pvm.c",
}


# firmware/lib/pvm_family.c: the LED colour of each search state (one home: led_states).
STATE_COLOURS = {
    code: STATE_NAMES.index(name) for code, name in led_state_codes(PVM_FAMILY_LED_STATES).items()
}
INITIAL_TURNS = {"random": "PVM_TURN_RANDOM", "left": "PVM_TURN_LEFT", "right": "PVM_TURN_RIGHT"}


def pvm_defines(config: PVMConfig) -> dict[str, object]:
    """The C program's compile-time options for a PVMConfig (the algorithm is its file)."""
    return {
        "PVM_CLASSIFY_STEP": int(config.classify == "step"),
        "PVM_STEP_TICKS": config.step_ticks,
        "PVM_TURN_AROUND_TICKS": config.turn_around_ticks,
        "PVM_SUCCESS_TICKS": config.success_ticks,
        "PVM_CUMULATIVE_FROM": config.cumulative_from_tick,
        "PVM_COLLISION_MM": config.collision_mm,
        "PVM_INITIAL_TURN": INITIAL_TURNS[config.initial_turn],
        "PVM_UID0_ONLY": int(config.transmitters == "uid0"),
        "PVM_W_MOMENTUM": config.weights[0],
        "PVM_W_COGNITIVE": config.weights[1],
        "PVM_W_SOCIAL": config.weights[2],
        "PVM_SOCIAL_MEMORY": config.social_memory_ticks,
    }


def native_pvm_controller(**options) -> NativeController:
    """A thesis controller in C from PVMConfig options, as program bundles make it."""
    config = PVMConfig(**options)
    controller = NativeController(
        FIRMWARE / SOURCES[config.algorithm],
        pvm_defines(config),
        colour_states=STATE_COLOURS,
        success_state=SUCCEEDED,
        name=config.algorithm,
    )
    controller.state_names = STATE_NAMES
    return controller

"""The world's rule sets, ours and Kilombo's, and the presets that name them.

A rule set fixes every modelling choice on which our world and Kilombo differ; each choice is
also a field of its own in ``WorldConfig`` that overrides the rule set when set, so a study
can switch one at a time. Kilombo's rules, as its public source defines them:

- motors (``motion.model``): each motor has offset 60 + N(0, offset_spread) and gain
  1 + N(0, slope_spread); its effect e = (value - offset) / 15 x gain counts only for
  0.5 <= e <= 2. Both effective: straight ahead at the robot's own speed, whatever the
  values. One effective: a pivot at e x turn rate about the leg 17 mm from the centre, 125.5
  degrees from the heading on the side it turns towards. Kilombo's source turns the robot
  clockwise with the *left* motor (mirrored against kilolib's naming, where the left motor
  alone turns left); the rule keeps that. Every robot's program uses the nominal values
  (offset + 15), as Kilombo's calibration globals are the same for every robot;
- contacts (``contacts.model``): bodies of radius 17 mm; each pair closer than 34 mm moves
  apart by 1 mm each per step along the centre line, a still robot (both motors off) by
  ``push_displacement`` instead, pairs taken in order once per step; no walls
  (``arena.walls``);
- time (``time_step_s``): one step of 0.02 s runs every robot's loop once, then moves the
  robots, resolves collisions and delivers messages; kilo_ticks = floor(t x 31), so several
  loops see one tick;
- messages: a robot transmits when kilo_ticks at the end of a step reaches its next slot,
  every 15 ticks (``comms.period_ticks``), the first slot uniform in 0..14; the measured
  distance is alpha x (d - 34) + 34 + noise, floored at 0 and cut to 8 bits
  (``comms.distance_estimate``); no CRC is checked and every message is delivered
  (``comms.delivery``);
- light: the field at the centre, truncated and clamped to 0..1023, as ours.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from sim_backend.world.config import BODY_DIAMETER_MM, TICKS_PER_SECOND, WorldConfig

KILOMBO_BODY_DIAMETER_MM = 34.0
ONE_TICK_TOLERANCE = 1e-6  # relative: single precision's rounding of 1/31 s is 3e-8
KILOMBO_INBOX = 64  # more than can arrive in one step: every message is delivered

RULE_SETS: dict[str, dict[str, object]] = {
    "station": dict(
        motors="station",
        contacts="station",
        walls=True,
        time_step_s="tick",
        period_ticks=16,
        distance_estimate="station",
        delivery="station",
    ),
    "kilombo": dict(
        motors="kilombo",
        contacts="kilombo",
        walls=False,
        time_step_s=0.02,
        period_ticks=15,
        distance_estimate="kilombo",
        delivery="kilombo",
    ),
}
# Where each rule is set in a WorldConfig: (section or None for the top level, field).
RULE_FIELDS: dict[str, tuple[str | None, str]] = {
    "motors": ("motion", "model"),
    "contacts": ("contacts", "model"),
    "walls": ("arena", "walls"),
    "time_step_s": (None, "time_step_s"),
    "period_ticks": ("comms", "period_ticks"),
    "distance_estimate": ("comms", "distance_estimate"),
    "delivery": ("comms", "delivery"),
}
PIVOT_RADIUS_MM = {"station": 16.5, "kilombo": 17.0}
BODY_MM = {"station": BODY_DIAMETER_MM, "kilombo": KILOMBO_BODY_DIAMETER_MM}

# Named presets: a rule set and the motion figures (``MotionConfig.preset``).
PRESETS: dict[str, tuple[str, str]] = {
    "thesis": ("station", "thesis"),
    "kilobot": ("station", "kilobot"),
    "kilombo": ("kilombo", "thesis"),  # Kilombo's rules with the figures the thesis ran
}
PresetName = Literal["thesis", "kilobot", "kilombo"]


@dataclass(frozen=True)
class Rules:
    """Every rule of one world, resolved from its rule set and its explicit fields."""

    motors: str
    contacts: str
    walls: bool
    time_step_s: float | None  # None: one loop per kilo_tick
    period_ticks: int
    distance_estimate: str
    delivery: str
    pivot_radius_mm: float
    body_diameter_mm: float
    inbox_size: int

    @property
    def ticks_per_step(self) -> float:
        """kilo_ticks per step (1.0 exactly when a step is a tick)."""
        return 1.0 if self.time_step_s is None else self.time_step_s * TICKS_PER_SECOND

    @property
    def one_loop_per_tick(self) -> bool:
        """Whether every step is one kilo_tick: ours, or a time step of 1/31 s within
        floating-point error (Kilombo reads its timeStep in single precision)."""
        return abs(self.ticks_per_step - 1.0) <= ONE_TICK_TOLERANCE


def rule_field(config: WorldConfig, key: str):
    """The value ``config`` sets for one rule (None: its rule set's)."""
    section, name = RULE_FIELDS[key]
    return getattr(config if section is None else getattr(config, section), name)


def set_rule(config: WorldConfig, key: str, value) -> WorldConfig:
    """``config`` with one rule set explicitly (the others unchanged)."""
    section, name = RULE_FIELDS[key]
    if section is None:
        return config.model_copy(update={name: value})
    part = getattr(config, section).model_copy(update={name: value})
    return config.model_copy(update={section: part})


def resolve_rules(config: WorldConfig) -> Rules:
    """The rules of ``config``: its rule set's, overridden by the fields it sets."""
    chosen = dict(RULE_SETS[config.rules])
    for key in RULE_FIELDS:
        value = rule_field(config, key)
        if value is not None:
            chosen[key] = value
    pivot = config.motion.pivot_radius_mm
    step = chosen["time_step_s"]
    return Rules(
        motors=chosen["motors"],
        contacts=chosen["contacts"],
        walls=bool(chosen["walls"]),
        time_step_s=None if step == "tick" else float(step),
        period_ticks=int(chosen["period_ticks"]),
        distance_estimate=chosen["distance_estimate"],
        delivery=chosen["delivery"],
        pivot_radius_mm=PIVOT_RADIUS_MM[chosen["motors"]] if pivot is None else pivot,
        body_diameter_mm=BODY_MM[chosen["contacts"]],
        inbox_size=KILOMBO_INBOX if chosen["delivery"] == "kilombo" else config.comms.inbox_size,
    )


def apply_preset(config: WorldConfig, name: str) -> WorldConfig:
    """``config`` under a named preset: its rule set and its motion figures."""
    rules, figures = PRESETS[name]
    motion = config.motion.model_copy(update={"preset": figures})
    return config.model_copy(update={"rules": rules, "motion": motion})

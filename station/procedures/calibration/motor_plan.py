"""What a motor calibration aims for and what it gives: its options, its steps, its result.

The options hold the targets (pivot rate each side, straight speed without drift), the sweep's
values, the measuring windows in lab seconds and the tolerances; the result holds every
robot's values, verified figures, errors against the targets and whether it reaches them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from ohc_protocol.calib import MOTOR_SAFE_MAX
from ohc_protocol.calibration_program import CheckMotion

RECORD = "motors.json"
MOTIONS = ("left", "right", "straight")
# A round of motion checks. Drive, half turn left, drive back, half turn left: the second
# half turn about the left leg undoes the first one's shift of the centre, so a robot near
# its targets ends where it began; then two half turns right. Every figure is the mean of
# two motions.
CHECK_SEQUENCE = (
    ("straight-a", "straight"),
    ("left-a", "left"),
    ("straight-b", "straight"),
    ("left-b", "left"),
    ("right-a", "right"),
    ("right-b", "right"),
)
CHECKS = {"left": CheckMotion.LEFT, "right": CheckMotion.RIGHT, "straight": CheckMotion.FORWARD}
FIGURES = ("rate_deg_s", "circle_deg_s", "radius_mm", "speed_mm_s", "drift_deg_s")
CONTACT_MM = 34.0  # centres closer than this: the robots (33 mm across) touch
WALL_MM = 17.5  # a centre closer than this to a wall: the robot (16.5 mm radius) touches it
HOMING_PLAN_S = 40.0  # lab seconds a homing takes, about (for the progress bar)
WORKING_MARGIN = 2.0  # units a straight value may lie outside the values a motor pivoted at


# When a robot counts as calibrated (the verification's figures): its pivot rates and speed
# within this share of the targets and its drift within this many degrees per 10 cm. The
# command's summary and the README quote these; the refining rounds stop at the tighter
# ``MotorOptions`` tolerances.
CALIBRATED_SHARE = 0.05
CALIBRATED_DRIFT_DEG_10CM = 1.0
CALIBRATED_TEXT = f"within {100 * CALIBRATED_SHARE:g}% and {CALIBRATED_DRIFT_DEG_10CM:g} deg/10 cm"


class MotorOptions(BaseModel):
    """Targets, the sweep, the windows (lab s) and when a robot counts as calibrated."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    turn_deg_s: float = Field(45.0, gt=0, description="target pivot rate, each side")
    speed_mm_s: float = Field(10.0, gt=0, description="target straight speed")
    force: bool = Field(False, description="allow motor values above kilolib's limit of 90")
    sweep_turn: tuple[int, ...] = Field((50, 58, 66, 74, 82, 90), min_length=2)
    sweep_straight: tuple[tuple[int, int], ...] = Field(
        ((62, 62), (74, 66), (68, 68), (66, 74), (74, 74)), min_length=3
    )
    turn_s: float = Field(4.0, gt=0, description="lab seconds of a check's pivot (a half turn)")
    straight_s: float = Field(8.0, gt=0, description="lab seconds of a check's straight drive")
    sweep_s: float = Field(2.0, gt=0, description="lab seconds of each motion of the sweep")
    settle_s: float = Field(0.6, ge=0, description="lab seconds of each window not measured")
    every_s: float = Field(0.1, gt=0, description="lab seconds between samples")
    command_s: float = Field(0.15, gt=0, description="lab seconds each message is broadcast")
    rounds: int = Field(3, ge=1, le=10, description="refining rounds with the program")
    probe_units: int = Field(3, ge=0, le=20, description="imbalance of a round's drives")
    turn_tolerance: float = Field(0.025, gt=0, description="pivot rate error to stop at")
    speed_tolerance: float = Field(0.025, gt=0, description="speed error to stop at")
    drift_tolerance_deg_10cm: float = Field(0.5, gt=0, description="drift to stop at")
    spacing_mm: float = Field(100.0, gt=0, description="robots' centres at least this far apart")
    upload_attempts: int = Field(3, ge=1, le=10, description="uploads until every robot runs")
    arena_mm: tuple[float, float] | None = Field(
        None,
        description="arena width and height (mm, centred): motions against a wall are left out",
    )

    @property
    def limit(self) -> int:
        """The highest motor value the calibration may use."""
        return 255 if self.force else MOTOR_SAFE_MAX

    @model_validator(mode="after")
    def _within_limit(self) -> MotorOptions:
        values = [*self.sweep_turn, *(v for pair in self.sweep_straight for v in pair)]
        if any(not 0 <= v <= 255 for v in values):
            raise ValueError("sweep values are motor values, 0..255")
        if max(values) > self.limit:
            raise ValueError(
                f"a sweep value of {max(values)} is above kilolib's safe limit "
                f"{MOTOR_SAFE_MAX}; give force to use it"
            )
        return self

    @property
    def shortest_window_s(self) -> float:
        """Lab seconds the shortest measuring window measures (after its settling)."""
        return min(self.sweep_s, self.turn_s, self.straight_s) - self.settle_s

    @model_validator(mode="after")
    def _windows_measure(self) -> MotorOptions:
        if self.shortest_window_s <= 0:
            raise ValueError("every window must be longer than settle_s")
        return self

    def plan_s(self, robots: int) -> float:
        """Lab seconds the calibration takes at most."""
        turn, straight = self.command_s + self.turn_s, self.command_s + self.straight_s
        steps = 2 * len(self.sweep_turn) + len(self.sweep_straight)
        sweep = steps * (self.command_s + self.sweep_s)
        checks = 4 * turn + 2 * straight
        writes = (2 * self.rounds + 1) * robots * self.command_s
        homing = 2 * HOMING_PLAN_S
        return sweep + writes + (self.rounds + 1) * checks + homing + 5 * self.command_s


@dataclass(frozen=True)
class MotorResult:
    """Per robot (order of ``uids``): the values written (turn_left, turn_right,
    straight_left, straight_right; NaN where none), the verified figures, the errors against
    the targets and which robots reach every target."""

    uids: np.ndarray
    values: np.ndarray  # (robots, 4)
    measured: dict[str, np.ndarray]  # left_deg_s, right_deg_s, speed_mm_s, drift_deg_10cm
    errors: dict[str, np.ndarray]  # left_pct, right_pct, speed_pct (signed), drift_deg_10cm
    reachable: np.ndarray  # (robots,) bool
    curves: dict[str, object]  # "left", "right": PivotCurve; "straight": StraightCurve
    lab_s: float
    spread_before_pct: float
    problems: tuple[str, ...] = field(default=())
    outcomes: dict[int, str | None] = field(default_factory=dict)  # uid -> None or why not
    before: tuple[int, ...] = field(default=())  # robots calibrated by an earlier run, kept

    @property
    def failed(self) -> dict[int, str]:
        """The robots left uncalibrated and why."""
        return {uid: why for uid, why in self.outcomes.items() if why is not None}

    def within(self, share: float, drift_deg_10cm: float) -> np.ndarray:
        """(robots,) whether every error is within ``share`` and the drift within its bound."""
        pct = 100 * share
        e = self.errors
        return (
            (np.abs(e["left_pct"]) <= pct)
            & (np.abs(e["right_pct"]) <= pct)
            & (np.abs(e["speed_pct"]) <= pct)
            & (np.abs(e["drift_deg_10cm"]) <= drift_deg_10cm)
        )

"""What a comparison needs to know besides the trajectories: the trial's facts and the settings.

``MatchContext`` holds the trial (field, minimum, success radius, what the simulator assumed
for each robot's motion, the clock offset); ``MatchSettings`` holds the analysis's tunable
numbers (grid step, envelope coverage, segmentation thresholds), with defaults that suit
Kilobots filmed at about 10 frames per second.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from station.procedures.matching.errors import MatchError

FieldFunction = Callable[[np.ndarray, np.ndarray], np.ndarray]


PivotRates = float | tuple[float, float]


def _per_robot(
    name: str, value: float | Mapping[int, PivotRates], uids: np.ndarray, width: int
) -> np.ndarray:
    """Values per uid, (robots, width), from a number for all or a mapping uid -> a number
    (or, for width 2, a pair)."""
    if isinstance(value, Mapping):
        missing = [int(u) for u in uids if int(u) not in value]
        if missing:
            raise MatchError(f"{name}: no value for uid(s) {missing}")
        rows = [np.broadcast_to(np.asarray(value[int(u)], dtype=float), (width,)) for u in uids]
        out = np.array(rows, dtype=float).reshape(len(uids), width)
    else:
        out = np.full((len(uids), width), float(value))
    if not np.all(np.isfinite(out)) or np.any(out < 0):  # 0: a robot the model holds still
        raise MatchError(f"{name}: every value must be a number >= 0, got {out.tolist()}")
    return out


@dataclass(frozen=True)
class MatchContext:
    """The trial's facts: the field, where its minimum is, what counts as success and what the
    simulator assumed for each robot's motion: a number for all, or a mapping uid -> value;
    a pivot rate may be a pair (left, right) for a robot whose two pivots differ.

    ``offset_s``: how much later the real run started than its t = 0 (RUN) says; the real
    sample at t_s is compared with the simulated one at t_s - offset_s.
    ``success_state``: the program's search state that declares success (None: not declared);
    rows whose ``state`` holds it count as succeeded, in either run.
    """

    field: FieldFunction
    minimum_mm: tuple[float, float]
    success_radius_mm: float
    assumed_speed_mm_s: float | Mapping[int, float]
    assumed_pivot_deg_s: float | Mapping[int, PivotRates]
    offset_s: float = 0.0
    success_state: int | None = None
    arena_mm: tuple[float, float] = (1113.0, 889.0)
    state_names: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        if not callable(self.field):
            raise MatchError(f"the field must be a function f(x_mm, y_mm), got {self.field!r}")
        if not self.success_radius_mm > 0:
            raise MatchError(f"success radius must be positive, got {self.success_radius_mm} mm")
        if not np.isfinite(self.offset_s):
            raise MatchError(f"offset must be a finite number of seconds, got {self.offset_s}")
        if len(self.minimum_mm) != 2 or not np.all(np.isfinite(self.minimum_mm)):
            raise MatchError(f"the field's minimum must be (x_mm, y_mm), got {self.minimum_mm}")

    def assumed_speeds(self, uids: np.ndarray) -> np.ndarray:
        """The simulator's straight speed per uid (robots,), mm/s."""
        return _per_robot("assumed straight speed", self.assumed_speed_mm_s, uids, 1)[:, 0]

    def assumed_pivots(self, uids: np.ndarray) -> np.ndarray:
        """The simulator's left and right pivot rates per uid (robots, 2), deg/s."""
        return _per_robot("assumed pivot rate", self.assumed_pivot_deg_s, uids, 2)


class MatchSettings(BaseModel):
    """The analysis's numbers (seconds, mm, mm/s, deg/s); every one has a working default."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    step_s: float | None = Field(
        None, gt=0, description="common grid step; default: the real run's median sample interval"
    )
    max_gap_s: float = Field(
        2.0, gt=0, description="longest loss of a robot bridged by interpolation"
    )
    coverage: float = Field(0.9, gt=0, lt=1, description="share of members the envelope holds")
    envelope_floor_mm: float = Field(
        5.0, ge=0, description="smallest envelope radius (the tracking precision)"
    )
    most_divergent: int = Field(3, ge=1, description="robots named as leaving the envelope most")
    still_s: float = Field(5.0, gt=0, description="how long a robot must stay still to succeed")
    still_mm: float = Field(5.0, gt=0, description="path length allowed while still")
    rate_window_s: float = Field(
        0.6, gt=0, description="window of the speed and turn-rate estimate"
    )
    straight_min_mm_s: float = Field(2.0, gt=0, description="slowest speed counted as driving")
    straight_max_deg_s: float = Field(6.0, gt=0, description="fastest turn counted as straight")
    pivot_min_deg_s: float = Field(8.0, gt=0, description="slowest turn counted as a pivot")
    min_segment_s: float = Field(1.0, gt=0, description="shortest segment measured")
    contact_mm: float = Field(
        40.0,
        ge=0,
        description="centre distance below which two robots may touch (33 mm bodies, the "
        "camera's error and a margin): their motion is not measured",
    )
    wall_mm: float = Field(
        20.0,
        ge=0,
        description="centre distance to the arena's wall below which a robot may touch it",
    )
    motion_sim_runs: int = Field(
        10, ge=1, description="simulated runs measured like the real one (the method's bias)"
    )
    series_points: int = Field(
        501, ge=2, description="most samples per time series in match.json and the recording"
    )

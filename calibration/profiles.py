"""Robot profiles: what calibration measured about each robot, one JSON file per uid.

A lab folder keeps them under ``profiles/<uid>.json``. A profile has a section per
procedure, each written when that procedure finishes (the others are kept): ``motors``
(the values written, the fitted response curves, the measured pivot rates, speed and drift,
the errors against the targets) and ``distance`` (the IR tables written and the message
model: reception probability and the distance estimate's bias and spread against the true
distance). Each section says when it was measured, with which camera and arena
calibration. The simulator loads a lab's profiles so its robots move and communicate like
the measured ones.
"""

from __future__ import annotations

from collections.abc import Iterable
from datetime import UTC, datetime
from pathlib import Path
from typing import Annotated

from pydantic import BaseModel, Field, ValidationError, model_validator

from calibration.errors import CalibrationError
from ohc_protocol.files import load_json_file, validate_file
from ohc_protocol.strict import StrictModel

PROFILES = "profiles"

# Physical bounds of what a Kilobot's calibration can measure, generous: a value outside
# them is a broken measurement or a broken file, never a robot. Kilobots pivot at about 45
# deg/s and drive at about 10 mm/s; a fitted rate rises by a few deg/s per motor unit.
MAX_PIVOT_DEG_S = 360.0
MAX_SPEED_MM_S = 100.0
MAX_DRIFT_DEG_10CM = 720.0  # a robot pivoting in place "drives" about 350 deg per 10 cm
MIN_PIVOT_SLOPE = 0.01  # deg/s per motor unit: a flatter line says the motor does nothing
MAX_PIVOT_SLOPE = 50.0
MAX_INTERCEPT_DEG_S = 20_000.0  # rate at value 0 of a line through the measured values
MAX_PLANE_SLOPE = 100.0  # mm/s or deg/s per motor unit of the straight planes
MAX_PLANE_INTERCEPT = 20_000.0
MAX_DISTANCE_MM = 1000.0

Motor = Annotated[float, Field(ge=0, le=255)]
Rate = Annotated[float, Field(ge=-MAX_PIVOT_DEG_S, le=MAX_PIVOT_DEG_S)]
Speed = Annotated[float, Field(ge=0, le=MAX_SPEED_MM_S)]
Drift = Annotated[float, Field(ge=-MAX_DRIFT_DEG_10CM, le=MAX_DRIFT_DEG_10CM)]
PlaneIntercept = Annotated[float, Field(ge=-MAX_PLANE_INTERCEPT, le=MAX_PLANE_INTERCEPT)]
PlaneSlope = Annotated[float, Field(ge=-MAX_PLANE_SLOPE, le=MAX_PLANE_SLOPE)]
Millimetres = Annotated[float, Field(ge=-MAX_DISTANCE_MM, le=MAX_DISTANCE_MM)]
Share = Annotated[float, Field(ge=0, le=1)]
Reading = Annotated[int, Field(ge=0, le=1023)]  # a 10-bit IR reading


class Provenance(StrictModel):
    """When a section was measured and with what."""

    measured_at: str = Field(description="ISO 8601 time, UTC")
    camera: str = Field("", description="the camera (device, URL or the simulator's)")
    arena_calibration: str = Field("", description="the arena calibration used")
    backend: str = Field("", description="sim, virtual or real")


class PivotFit(StrictModel):
    """rate (deg/s) = intercept + slope * value over the values low..high measured."""

    slope: Annotated[float, Field(ge=MIN_PIVOT_SLOPE, le=MAX_PIVOT_SLOPE)] | None
    intercept: Annotated[float, Field(ge=-MAX_INTERCEPT_DEG_S, le=MAX_INTERCEPT_DEG_S)] | None
    low: Motor | None
    high: Motor | None


class StraightFit(StrictModel):
    """speed (mm/s) and heading rate (deg/s) = c0 + c1 * left + c2 * right."""

    speed: tuple[PlaneIntercept | None, PlaneSlope | None, PlaneSlope | None]
    drift: tuple[PlaneIntercept | None, PlaneSlope | None, PlaneSlope | None]
    low: tuple[Motor | None, Motor | None]
    high: tuple[Motor | None, Motor | None]


class MotorProfile(StrictModel):
    """The motor values written and what they do."""

    turn_left: int | None = Field(ge=0, le=255)
    turn_right: int | None = Field(ge=0, le=255)
    straight_left: int | None = Field(ge=0, le=255)
    straight_right: int | None = Field(ge=0, le=255)
    target_turn_deg_s: float = Field(ge=1, le=MAX_PIVOT_DEG_S)
    target_speed_mm_s: float = Field(ge=0.5, le=MAX_SPEED_MM_S)
    left_deg_s: Rate | None = Field(description="measured pivot rate, left")
    right_deg_s: Rate | None = Field(description="measured pivot rate, right")
    speed_mm_s: Speed | None = Field(description="measured straight speed")
    drift_deg_10cm: Drift | None = Field(description="measured drift, deg per 10 cm")
    reachable: bool = Field(description="whether every target is within the robot's reach")
    left: PivotFit
    right: PivotFit
    straight: StraightFit
    provenance: Provenance


class MessageModel(StrictModel):
    """Reception probability and the distance estimate's bias and spread (mm) at true
    centre distances ``distance_mm`` (bin centres)."""

    distance_mm: tuple[Annotated[float, Field(ge=0, le=MAX_DISTANCE_MM)], ...]
    reception: tuple[Share | None, ...]
    bias_mm: tuple[Millimetres | None, ...]
    spread_mm: tuple[Annotated[float, Field(ge=0, le=MAX_DISTANCE_MM)] | None, ...]
    samples: tuple[Annotated[int, Field(ge=0)], ...]

    @model_validator(mode="after")
    def _one_length(self) -> MessageModel:
        lengths = {len(self.distance_mm), len(self.reception), len(self.bias_mm)}
        lengths |= {len(self.spread_mm), len(self.samples)}
        if len(lengths) > 1:
            raise ValueError("distance_mm, reception, bias_mm, spread_mm, samples differ in length")
        return self


class DistanceProfile(StrictModel):
    """The IR tables fitted (kilolib's format: 14 readings each), whether they were written
    to the robot, and the message model."""

    ir_low: tuple[Reading, ...] | None = Field(None, min_length=14, max_length=14)
    ir_high: tuple[Reading, ...] | None = Field(None, min_length=14, max_length=14)
    written: bool = Field(False, description="whether the tables were written to EEPROM")
    rms_error_mm: float | None = Field(
        None, ge=0, le=MAX_DISTANCE_MM, description="estimate_distance error, 33..100 mm"
    )
    message_model: MessageModel | None = None
    provenance: Provenance


class RobotProfile(StrictModel):
    """Everything calibration knows about one robot."""

    uid: int = Field(ge=0, le=0xFFFF)
    motors: MotorProfile | None = None
    distance: DistanceProfile | None = None


def now_iso() -> str:
    """The time now, ISO 8601 in UTC, to the second."""
    return datetime.now(UTC).replace(microsecond=0).isoformat()


def profile_path(folder: str | Path, uid: int) -> Path:
    """Where the profile of ``uid`` lives in a lab folder."""
    return Path(folder) / PROFILES / f"{uid}.json"


def load_profile(path: str | Path) -> RobotProfile:
    """One profile; a bad file is one CalibrationError naming it and the keys."""
    path = Path(path)
    data = load_json_file(path, what="profile", error=CalibrationError)
    profile = validate_file(RobotProfile, data, path, what="profile", error=CalibrationError)
    if path.stem != str(profile.uid):
        raise CalibrationError(f"profile {path}: holds uid {profile.uid}, not {path.stem}")
    return profile


def profile_problems(error: ValidationError) -> str:
    """A validation error as the keys at fault and what is wrong with each, on one line."""
    return "; ".join(
        f"{'.'.join(str(p) for p in item['loc']) or 'file'}: {item['msg']}"
        + (
            ""
            if "input" not in item or isinstance(item["input"], dict)
            else f" ({item['input']!r})"
        )
        for item in error.errors()
    )


def load_profiles(folder: str | Path) -> dict[int, RobotProfile]:
    """Every profile in a lab folder, by uid; a folder without profiles is an error."""
    root = Path(folder) / PROFILES
    if not root.is_dir():
        raise CalibrationError(f"lab {folder}: no {PROFILES}/ folder (run a calibration first)")
    profiles = [load_profile(path) for path in sorted(root.glob("*.json"))]
    if not profiles:
        raise CalibrationError(f"lab {folder}: {PROFILES}/ holds no profile")
    return {p.uid: p for p in sorted(profiles, key=lambda p: p.uid)}


def save_section(folder: str | Path, uid: int, **sections: BaseModel) -> Path:
    """Write ``sections`` (motors=..., distance=...) into the profile of ``uid``, keeping
    the sections already there."""
    path = profile_path(folder, uid)
    old = load_profile(path) if path.exists() else RobotProfile(uid=uid)
    profile = old.model_copy(update=sections)
    try:  # the merged profile is still valid, every value finite and within bounds
        RobotProfile.model_validate(profile.model_dump())
    except ValidationError as error:
        raise CalibrationError(f"profile {path}: {profile_problems(error)}") from None
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(path.name + ".part")
    temporary.write_text(profile.model_dump_json(indent=1) + "\n")
    temporary.replace(path)
    return path


def profiles_table(profiles: Iterable[RobotProfile]) -> str:
    """A fixed-width table: per robot the motor values, measured figures and IR figures."""
    header = (
        f"{'uid':>6} {'tl':>4} {'tr':>4} {'sl':>4} {'sr':>4} {'left°/s':>8} {'right°/s':>8} "
        f"{'mm/s':>6} {'°/10cm':>7} {'reach':>5} {'ir_rms':>6} {'p@50':>5} {'p@100':>5}  measured"
    )
    lines = [header]
    for p in profiles:
        m, d = p.motors, p.distance
        cells = [f"{p.uid:>6}"]
        if m is None:
            cells.append(
                f"{'-':>4} {'-':>4} {'-':>4} {'-':>4} {'-':>8} {'-':>8} {'-':>6} {'-':>7} {'-':>5}"
            )
        else:
            values = (m.turn_left, m.turn_right, m.straight_left, m.straight_right)
            cells.append(" ".join(_cell(v, 4, "d") for v in values))
            cells.append(_cell(m.left_deg_s, 8, ".1f"))
            cells.append(_cell(m.right_deg_s, 8, ".1f"))
            cells.append(_cell(m.speed_mm_s, 6, ".2f"))
            cells.append(_cell(m.drift_deg_10cm, 7, ".2f"))
            cells.append(f"{'yes' if m.reachable else 'NO':>5}")
        if d is None:
            cells.append(f"{'-':>6} {'-':>5} {'-':>5}")
        else:
            cells.append(_cell(d.rms_error_mm, 6, ".2f"))
            cells.append(_cell(_reception_at(d, 50.0), 5, ".2f"))
            cells.append(_cell(_reception_at(d, 100.0), 5, ".2f"))
        when = [s.provenance.measured_at for s in (m, d) if s is not None]
        cells.append(f" {max(when) if when else '-'}")
        lines.append(" ".join(cells))
    return "\n".join(lines)


def _cell(value, width: int, form: str) -> str:
    return f"{'-':>{width}}" if value is None else f"{value:>{width}{form}}"


def _reception_at(distance: DistanceProfile, mm: float) -> float | None:
    model = distance.message_model
    if model is None or not model.distance_mm:
        return None
    nearest = min(range(len(model.distance_mm)), key=lambda k: abs(model.distance_mm[k] - mm))
    return model.reception[nearest]

"""Who is who: every robot's kilo_uid read by the camera at once, bit by bit, with READUID.

The backend tracks the robots by their tags alone (a roster of tags, uid = tag), so the
camera can tell the bodies apart before anyone knows which uid runs inside which. Then:

1. a look: which tags are in view;
2. a short straight drive (CALIB STRAIGHT, the same values for every robot): each robot's
   heading offset, the angle from its tag's heading to its direction of travel;
3. READUID for each bit of the uid: a robot whose bit is 1 turns left, the others stand
   still; a heading change above ``turned_deg`` reads 1, below ``still_deg`` 0, anything
   between is unreadable (reported, never guessed). The first ``settle_s`` of each window
   are not measured: frames that reach the station late may still show the motion before;
4. RESET, so every robot reloads its own motor values (the drive changed them in RAM).

``roster.toml`` in the lab folder gets every robot read completely: a uid no other robot
has and a measured heading offset. Duplicate uids, robots never seen, robots that never
moved, robots whose uid reads 0 because they never turned and unreadable bits are
reported. Every step is kept in ``roster.json``, so an interrupted reading resumes, and a
reading run again with the same lab folder reads anew only the tags that failed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from calibration.errors import MeasurementError
from ohc_protocol.calib import MOTOR_SAFE_MAX, UID_BITS, calib_straight
from station.backend import Backend
from station.procedures.calibration import tracks as tr
from station.procedures.calibration.preflight import (
    check_frame_rate,
    check_placement,
    check_window,
)
from station.procedures.calibration.session import Session
from vision_tracker.roster import Roster, RosterEntry
from vision_tracker.tracker import wrap_angle

RECORD = "roster.json"
ROSTER_FILE = "roster.toml"
UNREADABLE = -1


class RosterOptions(BaseModel):
    """How the roster is read: bits, windows (lab s), the drive's value and the thresholds."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    bits: int = Field(UID_BITS, ge=1, le=UID_BITS, description="uid bits read (from bit 0)")
    bit_s: float = Field(2.5, gt=0, description="lab seconds each bit is watched")
    settle_s: float = Field(0.8, ge=0, description="lab seconds of a window left unmeasured")
    straight_value: int = Field(70, ge=1, le=255, description="both motors in the drive")
    straight_s: float = Field(4.0, gt=0, description="lab seconds of the straight drive")
    look_s: float = Field(1.0, gt=0, description="lab seconds of the first look")
    every_s: float = Field(0.25, gt=0, description="lab seconds between samples")
    command_s: float = Field(0.15, gt=0, description="lab seconds each command is broadcast")
    turned_deg: float = Field(12.0, gt=0, description="heading change that reads a 1")
    still_deg: float = Field(4.0, gt=0, description="heading change below which a bit is 0")
    moved_mm: float = Field(8.0, gt=0, description="drive displacement that shows a robot moves")
    spacing_mm: float = Field(50.0, gt=0, description="robots' centres at least this far apart")
    arena_mm: tuple[float, float] | None = Field(
        None, description="arena width and height (mm, centred): where the corner tags are"
    )
    force: bool = Field(False, description="allow a drive value above kilolib's safe limit")

    def plan_s(self) -> float:
        """Lab seconds the whole reading takes."""
        steps = self.look_s + self.command_s + self.straight_s
        return steps + self.bits * (self.command_s + self.bit_s) + 2 * self.command_s


@dataclass(frozen=True)
class RobotReading:
    """What was read for the robot carrying ``tag``: its uid (None unless every bit was read
    and it moved), the bits (1, 0 or UNREADABLE), its heading offset (deg, None if not
    measured) and whether it was seen and moved at all."""

    tag: int
    uid: int | None
    bits: tuple[int, ...]
    heading_offset_deg: float | None
    seen: bool
    moved: bool
    turned: bool
    problem: str | None = None


@dataclass(frozen=True)
class RosterResult:
    """Every tag's reading, the duplicate uids (uid -> tags), and the roster written."""

    readings: tuple[RobotReading, ...]
    duplicates: dict[int, tuple[int, ...]]
    roster: Roster
    roster_path: Path
    lab_s: float
    problems: tuple[str, ...] = field(default=())

    def uid_of(self, tag: int) -> int | None:
        """The uid read for ``tag`` (None if not read)."""
        return next((r.uid for r in self.readings if r.tag == tag), None)


def read_roster(
    backend: Backend,
    tags: Sequence[int],
    session: Session,
    options: RosterOptions | None = None,
) -> RosterResult:
    """Read every robot's uid and heading offset; ``backend`` tracks the robots by ``tags``
    (a roster of tags: each tag its own uid). Writes ``roster.toml`` in the lab folder."""
    options = options or RosterOptions()
    if options.straight_value > MOTOR_SAFE_MAX and not options.force:
        raise MeasurementError(
            f"straight value {options.straight_value} is above kilolib's safe limit "
            f"{MOTOR_SAFE_MAX}; give force to use it"
        )
    ids = np.array(sorted(int(t) for t in tags), dtype=np.int64)
    if ids.size == 0:
        raise MeasurementError("no tags given: which robots should be read?")
    started = backend.clock.now()
    record = _resumed(session, ids, options)
    redo = _to_redo(ids, record, options)
    if redo is None:
        _measure(backend, ids, session, options, record, _saver(session, record))
    else:
        _redo(backend, redo, session, options, record)
    readings = _readings(ids, record, options)
    duplicates = _duplicates(readings)
    roster = _roster(readings, duplicates)
    path = roster.save(session.folder.file(ROSTER_FILE))
    problems = tuple(_problems(readings, duplicates))
    for problem in problems:
        session.note(problem)
    return RosterResult(
        tuple(readings), duplicates, roster, path, backend.clock.now() - started, problems
    )


# ----- measuring -------------------------------------------------------------------------
def _resumed(session: Session, ids: np.ndarray, options: RosterOptions) -> dict:
    """The record to continue: the lab folder's, when it was made for the same tags."""
    record = session.folder.load(RECORD)
    fresh = {"tags": ids.tolist(), "options": options.model_dump(), "bits": {}}
    if record is None:
        return fresh
    if record.get("tags") != ids.tolist() or record.get("options") != options.model_dump():
        session.note(f"{RECORD}: made for other tags or options; reading the roster anew")
        return fresh
    done = len(record.get("bits", {}))
    session.note(f"resuming the roster: {done} of {options.bits} bits already read")
    return record


def _saver(session: Session, record: dict) -> Callable[[], object]:
    """What saves ``record`` to the lab folder."""
    return lambda: session.folder.save(RECORD, record)


def _complete(record: dict, options: RosterOptions) -> bool:
    """Whether every step of a reading is in ``record``."""
    steps = "look" in record and "straight" in record
    return steps and all(str(bit) in record["bits"] for bit in range(options.bits))


def _to_redo(ids: np.ndarray, record: dict, options: RosterOptions) -> list[int] | None:
    """The tags a run again reads anew: those a complete reading left out of the roster (or
    those of a redo under way); None while the first reading is not complete."""
    if "redo" in record:
        return list(record["redo"]["tags"])
    if not _complete(record, options):
        return None
    readings = _readings(ids, record, options)
    written = set(_roster(readings, _duplicates(readings)).tags.tolist())
    return [tag for tag in ids.tolist() if tag not in written]


def _redo(
    backend: Backend, tags: list[int], session: Session, options: RosterOptions, record: dict
) -> None:
    """Read again only ``tags`` (the others keep what was read), resumably: the redo's steps
    are kept in ``record["redo"]`` and merged into the reading when complete."""
    if not tags:
        session.note("every tag was read already; nothing to redo (a new LAB reads anew)")
        return
    redo = record.setdefault("redo", {"tags": tags, "bits": {}})
    session.note(f"redoing only the {len(tags)} tags that failed: {', '.join(map(str, tags))}")
    save = _saver(session, record)
    _measure(backend, np.array(tags, np.int64), session, options, redo, save)
    for key in ("look", "straight"):
        record[key].update(redo[key])
    for bit, changes in redo["bits"].items():
        record["bits"][bit].update(changes)
    del record["redo"]
    save()


def _measure(
    backend: Backend,
    ids: np.ndarray,
    session: Session,
    options: RosterOptions,
    record: dict,
    save: Callable[[], object],
) -> None:
    """Run the steps not yet in ``record``, calling ``save()`` after each."""
    if "look" not in record:
        session.check_cancel()
        backend.pause(options.command_s)
        check_frame_rate(backend, ids, min(options.bit_s, options.straight_s) - options.settle_s)
        look = tr.record(backend, options.look_s, options.every_s, ids)
        x, y = tr.column_median(look.x_mm), tr.column_median(look.y_mm)
        check_placement(backend, ids, x, y, options.spacing_mm, options.arena_mm)
        record["look"] = dict(zip(map(str, ids), look.seen_share.tolist(), strict=True))
        save()
    session.advance(options.look_s, "looking")
    if "straight" not in record:
        session.check_cancel()
        value = options.straight_value
        backend.calibrate(calib_straight(value, value), options.command_s)
        drive = tr.record(backend, options.straight_s, options.every_s, ids, options.settle_s)
        check_window(backend, drive, options.straight_s - options.settle_s, "straight drive")
        offset = wrap_angle(tr.travel_direction(drive) - tr.mean_heading(drive))
        record["straight"] = {
            str(tag): {"moved_mm": _num(moved), "offset_deg": _num(math.degrees(o))}
            for tag, moved, o in zip(
                ids,
                tr.displacement(drive),
                np.where(drive.measurable, offset, np.nan),
                strict=True,
            )
        }
        save()
    session.advance(options.command_s + options.straight_s, "straight drive")
    for bit in range(options.bits):
        if str(bit) not in record["bits"]:
            session.check_cancel()
            backend.read_uid(bit, options.command_s)
            window = tr.record(backend, options.bit_s, options.every_s, ids, options.settle_s)
            check_window(backend, window, options.bit_s - options.settle_s, f"uid bit {bit}")
            turned = np.degrees(tr.unwrapped_heading(window))
            # fmax/fmin skip NaN without warning; a robot never seen is left out below
            change = np.fmax.reduce(turned, axis=0, initial=-np.inf)
            change -= np.fmin.reduce(turned, axis=0, initial=np.inf)
            change = np.where(window.measurable, change, np.nan)
            record["bits"][str(bit)] = dict(zip(map(str, ids), map(_num, change), strict=True))
            save()
        session.advance(options.command_s + options.bit_s, f"uid bit {bit}")
    backend.pause(options.command_s)
    backend.reset(options.command_s)  # every robot reloads its own motor values
    session.advance(2 * options.command_s, "reset")


def _num(value: float) -> float | None:
    """A JSON number, or None for NaN."""
    return None if value is None or not np.isfinite(value) else float(value)


# ----- reading ---------------------------------------------------------------------------
def _readings(ids: np.ndarray, record: dict, options: RosterOptions) -> list[RobotReading]:
    """Every tag's bits, uid and heading offset from the measured record."""
    readings = []
    for tag in ids.tolist():
        key = str(tag)
        seen = (record["look"].get(key) or 0.0) > 0
        drive = record["straight"][key]
        moved = drive["moved_mm"] is not None and drive["moved_mm"] >= options.moved_mm
        changes = [record["bits"][str(b)][key] for b in range(options.bits)]
        bits = tuple(_bit(c, options) for c in changes)
        turned = any(b == 1 for b in bits)
        seen = seen or any(c is not None for c in changes) or drive["moved_mm"] is not None
        problem = None
        uid = None
        if not seen:
            problem = f"tag {tag}: never seen"
        elif not moved and not turned:
            problem = f"tag {tag}: never moved (not in the OHC's range, asleep or broken?)"
        elif UNREADABLE in bits:
            unread = [b for b, v in enumerate(bits) if v == UNREADABLE]
            problem = f"tag {tag}: uid bits {unread} unreadable (turned too little, or not seen)"
        elif not turned:
            problem = (
                f"tag {tag}: never turned, so its uid reads 0; is its turn-left value "
                "moving it? (not written to the roster)"
            )
        else:
            uid = sum(1 << b for b, v in enumerate(bits) if v == 1)
        offset = drive["offset_deg"] if moved else None
        if uid is not None and offset is None:
            problem = f"tag {tag}: uid {uid}, but its straight drive was not measured"
        readings.append(RobotReading(tag, uid, bits, offset, seen, moved, turned, problem))
    return readings


def _bit(change_deg: float | None, options: RosterOptions) -> int:
    if change_deg is None:
        return UNREADABLE
    if change_deg >= options.turned_deg:
        return 1
    if change_deg <= options.still_deg:
        return 0
    return UNREADABLE


def _duplicates(readings: list[RobotReading]) -> dict[int, tuple[int, ...]]:
    """uid -> the tags of the robots that share it (uids read more than once)."""
    by_uid: dict[int, list[int]] = {}
    for reading in readings:
        if reading.uid is not None:
            by_uid.setdefault(reading.uid, []).append(reading.tag)
    return {uid: tuple(tags) for uid, tags in sorted(by_uid.items()) if len(tags) > 1}


def _roster(readings: list[RobotReading], duplicates: dict[int, tuple[int, ...]]) -> Roster:
    """Robots read completely with a uid of their own."""
    entries = [
        RosterEntry(tag=r.tag, uid=r.uid, heading_offset_deg=round(r.heading_offset_deg, 2))
        for r in readings
        if r.uid is not None and r.uid not in duplicates and r.heading_offset_deg is not None
    ]
    return Roster(entries, source="calibrate roster")


def _problems(readings: list[RobotReading], duplicates: dict[int, tuple[int, ...]]):
    for reading in readings:
        if reading.problem is not None:
            yield reading.problem
    for uid, tags in duplicates.items():
        yield (
            f"uid {uid} is on {len(tags)} robots (tags {', '.join(map(str, tags))}): "
            "give all but one a new uid (not written to the roster)"
        )

"""The resumable record of a motor calibration (``motors.json`` in the lab folder).

Every step measured (by name: its motion, the values the robots ran and their figures), where
the robots started (their home), whether the program was uploaded and the last message
sequence number; an interrupted calibration resumes from it at the step where it stopped.
"""

from __future__ import annotations

import numpy as np

from calibration.columns import column_mean
from station.procedures.calibration.motor_plan import (
    CHECK_SEQUENCE,
    FIGURES,
    RECORD,
    MotorOptions,
)
from station.procedures.calibration.session import Session


class MotorRecord:
    """The record of one calibration of ``uids`` with ``options``, resumed from the lab
    folder when it was made for the same robots and options. A finished calibration's record
    says which robots succeeded: run again, it calibrates the others only (``uids`` then
    holds those)."""

    def __init__(self, session: Session, uids: np.ndarray, options: MotorOptions) -> None:
        self.session, self.options = session, options
        self.roster = np.asarray(uids, dtype=np.int64)
        self.data = self._resumed()
        self.uids = np.array(self.data["uids"], dtype=np.int64)

    def _fresh(self, uids: list[int], outcomes: dict[str, str | None]) -> dict:
        return {
            "roster": self.roster.tolist(),
            "uids": uids,
            "options": self.options.model_dump(mode="json"),
            "steps": {},
            "sequence": 0,
            "outcomes": outcomes,
        }

    def _resumed(self) -> dict:
        fresh = self._fresh(self.roster.tolist(), {})
        record = self.session.folder.load(RECORD)
        if record is None:
            return fresh
        roster = record.get("roster", record.get("uids"))
        if roster != fresh["roster"] or record.get("options") != fresh["options"]:
            self.session.note(f"{RECORD}: made for other robots or options; starting anew")
            return fresh
        if record.get("finished"):
            kept = {u: why for u, why in record.get("outcomes", {}).items() if why is None}
            again = [u for u in fresh["roster"] if str(u) not in kept]
            self.session.note(
                f"{len(kept)} robots calibrated before are kept; calibrating the other "
                f"{len(again)} again"
            )
            return self._fresh(again, kept)
        self.session.note(f"resuming: {len(record['steps'])} steps already measured")
        return {"roster": fresh["roster"], "outcomes": {}} | record

    @property
    def calibrated_before(self) -> tuple[int, ...]:
        """Robots an earlier run calibrated (kept, not measured again)."""
        return tuple(sorted(int(u) for u, why in self.data["outcomes"].items() if why is None))

    def finish(self, outcomes: dict[int, str | None]) -> None:
        """Keep every robot's outcome (None: calibrated) and mark the calibration finished."""
        self.data["outcomes"].update({str(u): why for u, why in outcomes.items()})
        self.data["finished"] = True
        self.save()

    @property
    def steps(self) -> dict:
        """The steps measured so far, by name."""
        return self.data["steps"]

    def put(self, name: str, step: dict) -> None:
        """Keep step ``name`` (arrays stored NaN-safe) and save the record."""
        self.steps[name] = {k: v if k == "motion" else to_json(v) for k, v in step.items()}
        self.save()

    def step(self, name: str) -> dict[str, np.ndarray]:
        """Stored step ``name`` with its lists as float arrays."""
        return from_json(self.steps[name])

    def save(self) -> None:
        self.session.folder.save(RECORD, self.data)

    def next_sequence(self) -> int:
        """The next message sequence number (0..255, kept across a resume)."""
        self.data["sequence"] = (self.data["sequence"] + 1) % 256
        return self.data["sequence"]

    def points(self, motion: str) -> dict[str, np.ndarray]:
        """Every measured step of ``motion`` stacked (steps, robots), with each step's
        quality: a heading rate's error falls with the cube of the time watched."""
        steps = [from_json(s) for s in self.steps.values() if s["motion"] == motion]
        if not steps:
            return {}
        points = {k: np.stack([s[k] for s in steps]) for k in ("left", "right", *FIGURES)}
        o = self.options
        reference = o.straight_s if motion == "straight" else o.turn_s
        looked = np.array([s["measured_s"] for s in steps])
        points["quality"] = (np.clip(looked / reference, 0.0, 1.0) ** 3)[:, None]
        return points

    def check_figures(self, prefix: str) -> dict[str, np.ndarray] | None:
        """A round of checks' figures per robot: pivot rates, mean speed and drift of its two
        drives; None until the whole round was measured."""
        if any(f"{prefix}-{suffix}" not in self.steps for suffix, _ in CHECK_SEQUENCE):
            return None
        got = {suffix: self.step(f"{prefix}-{suffix}") for suffix, _ in CHECK_SEQUENCE}

        def mean(motion: str, key: str) -> np.ndarray:
            """The two motions' mean, or the one measured (the other disturbed)."""
            return column_mean(np.stack([got[f"{motion}-a"][key], got[f"{motion}-b"][key]]))

        speed = mean("straight", "speed_mm_s")
        with np.errstate(all="ignore"):
            drift_10cm = mean("straight", "drift_deg_s") / speed * 100.0
        return {
            "left_deg_s": mean("left", "rate_deg_s"),
            "right_deg_s": mean("right", "rate_deg_s"),
            "speed_mm_s": speed,
            "drift_deg_10cm": drift_10cm,
        }


def to_json(array) -> list:
    """A NaN-safe JSON list (None for NaN)."""
    a = np.asarray(array, float)
    return np.where(np.isfinite(a), a, None).tolist()


def from_json(step: dict) -> dict[str, np.ndarray]:
    """A stored step's lists as float arrays (None -> NaN)."""
    arrays: dict = {
        k: np.array(step[k], dtype=float)
        for k in ("left", "right", "values", *FIGURES)
        if k in step
    }
    return arrays | {k: step[k] for k in ("motion", "measured_s") if k in step}

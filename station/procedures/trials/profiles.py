"""A lab's robot profiles for the simulated side of a trial (``--profiles LAB``).

A calibrated lab folder holds one profile per robot (``LAB/profiles/<uid>.json``, written by
``kilostation calibrate``); the simulator makes the robots that have one move as measured.
They are read before any work, so a bad folder is one line and nothing is made.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from station.errors import StationError

if TYPE_CHECKING:
    from calibration.profiles import RobotProfile


class ProfilesError(StationError):
    """A lab folder whose profiles cannot be read."""


@dataclass(frozen=True)
class LabProfiles:
    """A lab's robot profiles: the folder ``lab`` and the profiles by uid."""

    lab: Path
    robots: dict[int, RobotProfile]


def load_lab_profiles(lab: Path, option: str = "--profiles") -> LabProfiles:
    """The profiles in lab folder ``lab``; a folder without readable ones is one error
    naming ``option`` and the file."""
    from calibration.errors import CalibrationError
    from calibration.profiles import load_profiles

    try:
        return LabProfiles(Path(lab), load_profiles(lab))
    except CalibrationError as error:
        raise ProfilesError(f"{option}: {error}") from None

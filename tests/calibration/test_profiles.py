"""Robot profile files: a wrong value is one error naming the file and the key."""

from __future__ import annotations

import json

import pytest

from calibration.errors import CalibrationError
from calibration.profiles import (
    DistanceProfile,
    Provenance,
    load_profile,
    profile_path,
    save_section,
)


def test_a_saved_distance_section_loads_back(tmp_path):
    section = DistanceProfile(rms_error_mm=1.5, provenance=Provenance(measured_at="2024-05-01"))
    path = save_section(tmp_path, 7, distance=section)
    assert load_profile(path).distance == section


@pytest.mark.parametrize("number", ["NaN", "Infinity", "-Infinity"])
def test_a_number_that_is_not_finite_is_named(tmp_path, number):
    path = profile_path(tmp_path, 7)
    path.parent.mkdir()
    provenance = json.dumps({"measured_at": "2024-05-01"})
    path.write_text(
        f'{{"uid": 7, "distance": {{"rms_error_mm": {number}, "provenance": {provenance}}}}}'
    )
    with pytest.raises(CalibrationError) as caught:
        load_profile(path)
    problem = "is not a number (NaN)" if number == "NaN" else "Input should be a finite number"
    assert str(caught.value) == (f"profile {path}: distance.rms_error_mm: {problem}")

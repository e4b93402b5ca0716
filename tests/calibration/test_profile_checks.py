"""Profiles are checked when written and when read: a value that is not finite or outside a
Kilobot's physical bounds is one line naming the file and the key, before any work."""

from __future__ import annotations

import json

import pytest

from calibration.errors import CalibrationError
from calibration.profiles import DistanceProfile, MessageModel, Provenance, save_section

from .test_profiles_in_sim import hand_profile

SPEC = (
    'program = "calibration"\nduration_s = 4\nsample_hz = 2\nseed = 3\n[robots]\ncount = 1\n'
    '[placement]\nkind = "explicit"\nposes = [[0.0, 0.0, 0.0]]\n'
)
BAD = [
    (("motors", "left", "slope"), 1e-27, "motors.left.slope"),
    (("motors", "speed_mm_s"), float("nan"), "motors.speed_mm_s"),
    (("motors", "turn_left"), 300, "motors.turn_left"),
    (("motors", "drift_deg_10cm"), 3158.0, "motors.drift_deg_10cm"),
    (("distance", "message_model", "reception", 1), 1.5, "distance.message_model.reception[1]"),
    (("distance", "ir_low", 0), 5000, "distance.ir_low[0]"),
]


def a_lab(tmp_path):
    """A lab folder with one valid profile (uid 4): motors and distance sections."""
    lab = tmp_path / "lab"
    model = MessageModel(
        distance_mm=(40.0, 80.0), reception=(0.95, 0.8), bias_mm=(1.0, -2.0),
        spread_mm=(1.0, 2.0), samples=(100, 80),
    )  # fmt: skip
    distance = DistanceProfile(
        ir_low=tuple(range(900, 200, -50)), ir_high=tuple(range(1000, 300, -50)),
        message_model=model, provenance=Provenance(measured_at="2026-01-01T00:00:00+00:00"),
    )  # fmt: skip
    save_section(lab, 4, motors=hand_profile(4, 10.0), distance=distance)
    return lab


def spoil(lab, keys, value):
    """Set the value at ``keys`` in uid 4's profile file."""
    path = lab / "profiles" / "4.json"
    data = json.loads(path.read_text())
    inner = data
    for key in keys[:-1]:
        inner = inner[key]
    inner[keys[-1]] = value
    path.write_text(json.dumps(data))  # NaN as JSON's NaN, as a careless writer leaves it
    return path


@pytest.mark.parametrize(("keys", "value", "named"), BAD)
def test_a_bad_profile_value_is_one_line_before_a_trial_runs(tmp_path, capsys, keys, value, named):
    from station.apps.cli import main

    path = spoil(a_lab(tmp_path), keys, value)
    spec = tmp_path / "trial.toml"
    spec.write_text(SPEC)
    out = tmp_path / "out"
    args = ["trial", "run", str(spec), "--backend", "sim", "--out", str(out)]
    assert main([*args, "--profiles", str(tmp_path / "lab")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert f"profile {path}" in err and named in err
    assert not out.exists()  # before any work


def test_trial_match_reads_and_checks_the_profiles_before_any_work(tmp_path, capsys):
    from station.apps.cli import main

    path = spoil(a_lab(tmp_path), ("motors", "left", "slope"), 1e-27)
    spec = tmp_path / "trial.toml"
    spec.write_text(SPEC)
    out = tmp_path / "out"
    args = ["trial", "match", str(spec), "--out", str(out), "--runs", "2"]
    assert main([*args, "--profiles", str(tmp_path / "lab")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"profile {path}" in err and "motors.left.slope" in err
    assert not out.exists()


def test_a_bad_value_is_refused_when_a_profile_is_written(tmp_path):
    lab = a_lab(tmp_path)
    bad = hand_profile(4, 10.0).model_copy(update={"speed_mm_s": float("inf")})
    with pytest.raises(CalibrationError, match=r"profiles/4.json: motors.speed_mm_s"):
        save_section(lab, 4, motors=bad)

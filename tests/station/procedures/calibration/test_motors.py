"""`calibrate motors`: every robot within 5% of the targets and drifting less than 1 degree
per 10 cm afterwards, judged by the virtual lab's hidden truths, not by the station."""

from __future__ import annotations

import json

import numpy as np
import pytest
from pydantic import ValidationError

from calibration.errors import Interrupted, MeasurementError
from calibration.profiles import load_profiles, profiles_table
from sim_backend.programs import load_registry
from sim_backend.virtual_lab.true_motion import reach_of, true_figures
from station.procedures.calibration.motor_plan import RECORD
from station.procedures.calibration.motors import MotorOptions, calibrate_motors
from station.procedures.calibration.session import Session
from tests.calibration.rigs import counting_cancel, robot_backend

PROGRAM = load_registry().get("calibration").program
ARENA = (1113.0, 889.0)


def quiet(tmp_path, **options) -> Session:
    return Session(tmp_path / "lab", notify=lambda text: None, **options)


def spread_pct(figures: dict[str, np.ndarray]) -> float:
    """The largest (max - min) / median of the pivot rates and the speed, percent."""
    return max(
        100 * np.ptp(figures[k]) / np.median(figures[k])
        for k in ("left_deg_s", "right_deg_s", "speed_mm_s")
    )


def test_every_robot_that_can_reach_the_targets_ends_within_5_percent(tmp_path):
    uids = list(range(1, 9))
    with robot_backend(uids, seed=4) as backend:
        before = true_figures(backend.live)
        reach = reach_of(backend.live)
        result = calibrate_motors(backend, PROGRAM, quiet(tmp_path), MotorOptions(arena_mm=ARENA))
        after = true_figures(backend.live)  # what the EEPROM values now make each robot do
    assert spread_pct(before) >= 25.0
    can = (reach["left_deg_s"] >= 45.0) & (reach["right_deg_s"] >= 45.0)
    can &= reach["speed_mm_s"] >= 10.0
    assert can.sum() >= len(uids) - 2  # a weak robot or two at most
    for key, target in (("left_deg_s", 45.0), ("right_deg_s", 45.0), ("speed_mm_s", 10.0)):
        error = np.abs(after[key][can] / target - 1)
        assert (error < 0.05).all(), (key, np.round(100 * error, 1))
    assert (np.abs(after["drift_deg_10cm"][can]) < 1.0).all(), after["drift_deg_10cm"][can]
    # The station says which robots cannot reach, and only those.
    assert np.array_equal(result.reachable, can)
    for uid in np.asarray(uids)[~can]:
        assert any(p.startswith(f"robot {uid}:") for p in result.problems)
    assert result.lab_s < 600.0  # the goal: under 10 lab minutes
    # Its own verification agrees with the truths.
    measured = result.errors["speed_pct"][can]
    assert np.allclose(measured, 100 * (after["speed_mm_s"][can] / 10 - 1), atol=1.0)
    # Every robot has a profile with the values its EEPROM holds.
    profiles = load_profiles(tmp_path / "lab")
    assert sorted(profiles) == uids
    eeprom = backend.live.swarm.eeprom
    for row, uid in enumerate(uids):
        motors = profiles[uid].motors
        if can[row]:
            assert (motors.turn_left, motors.straight_right) == (
                eeprom[row, 0x05],
                eeprom[row, 0x14],
            )
    assert "uid" in profiles_table(profiles.values()).splitlines()[0]


def test_an_interrupted_calibration_resumes_and_measures_nothing_twice(tmp_path):
    options = MotorOptions(
        sweep_turn=(58, 66, 74, 82), rounds=1, turn_s=3.0, straight_s=4.0, arena_mm=ARENA
    )
    uids = [3, 9, 17]
    with robot_backend(uids, seed=2) as backend:
        with pytest.raises(Interrupted):
            calibrate_motors(backend, PROGRAM, quiet(tmp_path, cancel=counting_cancel(8)), options)
        kept = json.loads((tmp_path / "lab" / RECORD).read_text())["steps"]
        assert 0 < len(kept) < 8
        done: list[str] = []
        session = quiet(tmp_path, progress=lambda lab_s, what: done.append(what))
        result = calibrate_motors(backend, PROGRAM, session, options)
    assert len(result.uids) == 3
    steps = json.loads((tmp_path / "lab" / RECORD).read_text())["steps"]
    assert set(kept) <= set(steps)  # nothing measured before was measured again...
    assert all(kept[name] == steps[name] for name in kept)  # ...or changed


def test_values_above_kilolibs_limit_need_force():
    with pytest.raises(ValidationError, match="above kilolib's safe limit 90"):
        MotorOptions(sweep_turn=(60, 95))
    assert MotorOptions(sweep_turn=(60, 95), force=True).limit == 255


def test_a_robot_with_the_broadcast_uid_is_refused(tmp_path):
    from station.backend.sim import SimBackend
    from tests.calibration.rigs import spread_out
    from vision_tracker.roster import Roster

    roster = Roster.from_tags([1, 2], [1, 0xFFFF])
    backend = SimBackend(
        spread_out(2, 1), uids=[1, 0xFFFF], tracked=True, tags=[1, 2], roster=roster
    )
    with backend, pytest.raises(MeasurementError, match="addresses every robot"):
        calibrate_motors(backend, PROGRAM, quiet(tmp_path))


def test_the_stock_path_refines_and_saves_one_robot_at_a_time(tmp_path):
    uids = [2, 5, 7]
    placed: list[int | None] = []
    with robot_backend(uids, seed=5) as backend:
        reach = reach_of(backend.live)

        def place(uid):
            placed.append(uid)
            backend.reach(None if uid is None else [uid])  # the user moves the robots

        result = calibrate_motors(
            backend, PROGRAM, quiet(tmp_path), MotorOptions(arena_mm=ARENA), place=place
        )
        after = true_figures(backend.live)
        saved_uids = backend.live.swarm.eeprom[:, 0xB0]
    assert placed == [2, 5, 7, None]
    can = (reach["left_deg_s"] >= 45) & (reach["right_deg_s"] >= 45) & (reach["speed_mm_s"] >= 10)
    assert can.sum() == 2  # a lab this small has one weak robot
    for key, target in (("left_deg_s", 45.0), ("right_deg_s", 45.0), ("speed_mm_s", 10.0)):
        assert (np.abs(after[key][can] / target - 1) < 0.05).all(), (key, after[key])
    assert (np.abs(after["drift_deg_10cm"][can]) < 1.0).all(), after["drift_deg_10cm"]
    assert saved_uids.tolist() == uids  # CALIB SAVE stored each robot's uid with its values
    assert np.array_equal(result.within(0.05, 1.0), can) and np.array_equal(result.reachable, can)

"""Calibrations check before they measure and fail loudly: a robot that never runs the
calibration program is named and gets no profile (the command exits 3), a run again redoes
only the robots that failed, a camera too slow for the windows is refused with the time
scale that would work, badly placed robots are named, and an empty window is no crash."""

from __future__ import annotations

import re

import numpy as np
import pytest

from sim_backend.programs import load_registry
from station.procedures.calibration import tracks as tr
from station.procedures.calibration.motor_plan import RECORD
from station.procedures.calibration.motors import MotorOptions, calibrate_motors
from station.procedures.calibration.preflight import (
    NotReady,
    frame_rate_problem,
    placement_problems,
    robots_running,
)
from station.procedures.calibration.session import Session
from tests.calibration.rigs import robot_backend

PROGRAM = load_registry().get("calibration").program
ARENA = (1113.0, 889.0)
SHORT = MotorOptions(
    sweep_turn=(58, 66, 74, 82), rounds=1, turn_s=3.0, straight_s=4.0, arena_mm=ARENA
)


def quiet(tmp_path) -> Session:
    return Session(tmp_path / "lab", notify=lambda text: None)


def test_a_robot_out_of_reach_is_named_gets_no_profile_and_a_run_again_redoes_only_it(tmp_path):
    uids = [3, 9, 17]
    with robot_backend(uids, seed=2) as backend:
        backend.reach([3, 17])  # robot 9 never hears the OHC: it never runs the program
        first = calibrate_motors(backend, PROGRAM, quiet(tmp_path), SHORT)
        assert "did not run the calibration program after 3 uploads" in first.failed[9]
        profiles = sorted(p.stem for p in (tmp_path / "lab" / "profiles").glob("*.json"))
        assert "9" not in profiles
        calibrated = [u for u in uids if first.outcomes[u] is None]
        assert calibrated  # the others were measured and written
        assert all(str(u) in profiles for u in calibrated)
        backend.reach(None)  # robot 9 put back under the OHC
        second = calibrate_motors(backend, PROGRAM, quiet(tmp_path), SHORT)
    assert sorted(second.uids.tolist()) == sorted(first.failed)  # exactly the failed ones
    assert second.before == tuple(calibrated)
    assert second.outcomes[9] is None or "did not run" not in second.outcomes[9]


def test_robots_running_names_the_robots_that_answer_the_programs_drive(tmp_path):
    with robot_backend([2, 5, 8], seed=1) as backend:
        backend.reach([2, 8])
        backend.upload(PROGRAM)
        backend.run(0.15)
        sequence = iter(range(1, 256))
        running = robots_running(
            backend, [2, 5, 8], value=68, command_s=0.15, next_sequence=lambda: next(sequence)
        )
    assert running == {2, 8}


def test_a_camera_too_slow_for_the_windows_is_refused_with_the_scale_that_works(tmp_path):
    slow = robot_backend([1, 2], camera_fps=2.0, paced=True, time_scale=8.0)
    with slow as backend, pytest.raises(NotReady) as error:
        calibrate_motors(backend, PROGRAM, quiet(tmp_path), SHORT)
    found = re.search(
        r"only ([\d.]+) tracked frames per lab s at --time-scale 8; the windows .* need "
        r"([\d.]+): use --time-scale (\d+) or lower$",
        str(error.value),
    )
    assert found, str(error.value)
    rate, need, scale = (float(g) for g in found.groups())
    assert 2.0 <= rate <= 2.5 and scale == int(8 * rate / need)  # the frames a wall s gives
    assert not (tmp_path / "lab" / "profiles").exists()  # refused before any measurement
    assert not (tmp_path / "lab" / RECORD).exists()


def test_the_suggested_scale_follows_the_frames_a_wall_second_gives():
    assert frame_rate_problem(4.0, 1.4, 10.0) is None
    assert frame_rate_problem(3.1, 1.4, 10.0).endswith("use --time-scale 8 or lower")
    assert frame_rate_problem(0.5, 1.4, 2.0).endswith("use --time-scale 0.2 or lower")
    assert "is the camera seeing the robots?" in frame_rate_problem(0.0, 1.4, 10.0)


def test_robots_on_a_corner_tag_or_too_close_are_named():
    uids = np.array([1, 2, 3, 4])
    x = np.array([0.0, 60.0, 500.0, np.nan])
    y = np.array([0.0, 0.0, 390.0, 0.0])
    corners = ({586: (506.5, 394.5)}, 60.0)
    problems = placement_problems(uids, x, y, 100.0, corners)
    assert problems == [
        "robot 3 covers corner tag 586",
        "robot 1 is 60 mm from robot 2",
        "robot 2 is 60 mm from robot 1",
    ]


def test_badly_placed_robots_stop_the_calibration_before_it_measures(tmp_path):
    close = robot_backend([1, 2, 3], spacing_mm=60.0)
    refused = pytest.raises(NotReady, match=r"100 mm apart: robot 1 is 60 mm .*kilostation place")
    with close as backend, refused:
        calibrate_motors(backend, PROGRAM, quiet(tmp_path), SHORT)


def test_an_empty_window_gives_no_figures_and_no_crash():
    empty = tr.tracks_from_batches([], np.array([1, 2]))
    assert np.isnan(tr.heading_rate(empty)).all() and np.isnan(tr.displacement(empty)).all()
    assert tr.unwrapped_heading(empty).shape == (0, 2)


def test_the_command_tables_every_robots_outcome_and_exits_3_when_one_is_left(tmp_path, capsys):
    from station.apps.cli import main
    from vision_tracker.roster import Roster

    lab = tmp_path / "lab"
    lab.mkdir()
    Roster.from_tags([1, 2, 9]).save(lab / "roster.toml")  # robot 9 is not in the lab
    args = ["calibrate", "motors", str(lab), "--backend", "sim", "--robots", "2", "--rounds", "1"]
    assert main(args) == 3
    captured = capsys.readouterr()
    rows = {line.split()[0]: line for line in captured.out.splitlines()[1:]}
    assert "FAILED: never seen by the camera" in rows["9"]
    assert not (lab / "profiles" / "9.json").exists()
    assert "run again with this LAB to redo the" in captured.err
    assert "Traceback" not in captured.err and "Warning" not in captured.err

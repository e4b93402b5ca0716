"""`calibrate distance`: a survey heard by a wired listener recovers its hidden IR tables and
its reception curve, judged by the virtual lab's truths."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from calibration.errors import MeasurementError
from calibration.ir_tables import fit_tables
from calibration.message_model import bin_edges, decreasing_fit
from calibration.profiles import load_profiles
from ohc_protocol.ir_distance import estimate_distance, table_distances_mm
from sim_backend.programs import load_registry
from sim_backend.virtual_lab import eeprom as ee
from station.procedures.calibration.distance import DistanceOptions, calibrate_distance
from station.procedures.calibration.preflight import NotReady
from station.procedures.calibration.session import Session
from tests.calibration.rigs import robot_backend

REGISTRY = load_registry()
PROGRAMS = {
    "survey_program": REGISTRY.get("survey").program,
    "calibration_program": REGISTRY.get("calibration").program,
}
UIDS = list(range(1, 17))  # a 4 x 4 grid, 50 mm apart
LISTENER = 6  # one of the four inside


def quiet(tmp_path, notes=None) -> Session:
    return Session(tmp_path / "lab", notify=(notes.append if notes is not None else print))


def test_the_listeners_tables_and_reception_curve_are_recovered(tmp_path):
    notes: list[str] = []
    with robot_backend(UIDS, seed=3, spacing_mm=50.0) as backend:
        port = backend.wire_listener(LISTENER)
        result = calibrate_distance(backend, LISTENER, port, quiet(tmp_path, notes), **PROGRAMS)
        truths = backend.truths
        row = UIDS.index(LISTENER)
        image = backend.live.swarm.eeprom[row : row + 1]
        again = calibrate_distance(
            backend, LISTENER, port, quiet(tmp_path, notes), **PROGRAMS,
            options=DistanceOptions(write=False),
        )  # fmt: skip
    # estimate_distance with the fitted tables, from the robot's true mean readings.
    d = np.linspace(33.0, 100.0, 400)
    low, high = truths.readings(d, np.full(d.size, row))
    tables = [np.array(t, float) for t in (result.tables.low, result.tables.high)]
    rms = np.sqrt(np.mean((estimate_distance(low, high, *tables) - d) ** 2))
    assert rms < 2.0, rms
    factory = [ee.read_table(backend.live.swarm.eeprom[:1], a)[0] for a in (ee.IR_LOW, ee.IR_HIGH)]
    assert list(ee.read_table(image, ee.IR_LOW)[0]) == list(result.tables.low)  # written
    assert list(ee.read_table(image, ee.IR_HIGH)[0]) == list(result.tables.high)
    assert not np.array_equal(factory[1], result.tables.high)  # another robot keeps its own
    # The reception curve, bin by bin, against the hidden one at the same distances.
    sent = result.survey.sent_distance_mm
    hidden = truths.reception(sent, np.full(sent.size, row))
    edges = bin_edges()
    compared = 0
    for k, fitted in enumerate(result.model.reception):
        inside = (sent >= edges[k]) & (sent < edges[k + 1])
        if fitted is None:
            continue
        assert abs(fitted - hidden[inside].mean()) <= 0.05, (edges[k], fitted)
        compared += 1
    assert compared >= 11  # 30..140 mm at least
    # The profile keeps it; a second run fits again from the kept survey.
    profile = load_profiles(tmp_path / "lab")[LISTENER]
    assert profile.distance.ir_high == result.tables.high
    assert any("surveyed before" in note for note in notes)
    assert again.tables == result.tables and again.survey.sender.size == result.survey.sender.size


def test_a_robot_not_wired_to_the_port_is_named(tmp_path):
    with robot_backend(UIDS[:4], seed=1, spacing_mm=50.0) as backend:
        port = backend.wire_listener(2)
        with pytest.raises(MeasurementError, match="robot 3 never said it was listening"):
            calibrate_distance(
                backend, 3, port, quiet(tmp_path), **PROGRAMS,
                options=DistanceOptions(survey_s=5.0),
            )  # fmt: skip


def test_flat_or_sparse_readings_are_refused():
    d = np.repeat(table_distances_mm(), 20) + np.tile(np.linspace(-2, 2, 20), 14)
    falling = 1000 * np.exp(-(d - 33) / 28.7)
    with pytest.raises(MeasurementError, match="too flat or noisy"):
        fit_tables(d, np.full(d.size, 300.0), falling, who="robot 9")  # a flat low-gain table
    near = d < 70
    with pytest.raises(MeasurementError, match="too few readings near 78, 83, 88, 93, 98 mm"):
        fit_tables(d[near], 700 * np.exp(-(d[near] - 33) / 22.4) + 20, falling[near])
    tables = fit_tables(d, 700 * np.exp(-(d - 33) / 22.4) + 20, falling)
    assert abs(tables.high[0] - 1000) <= 2 and abs(tables.high[13] - 1000 * np.exp(-65 / 28.7)) <= 1


@given(st.lists(st.floats(0, 1), min_size=1, max_size=20))
def test_the_reception_fit_never_rises_and_keeps_what_already_falls(rates):
    rate = np.array(rates)
    weight = np.ones(rate.size)
    fitted = decreasing_fit(rate, weight)
    assert (np.diff(fitted) <= 1e-12).all()
    assert np.isclose(fitted.mean(), rate.mean())  # pooling keeps the weighted mean
    falling = np.sort(rate)[::-1]
    assert np.allclose(decreasing_fit(falling, weight), falling)


def test_through_the_virtual_labs_pty_camera_stream_and_debug_serial_pty(tmp_path):
    from station.backend.real import VirtualBackend

    lab = {"robots": 9, "seed": 2, "time_scale": 5.0}  # 10x: too few frames beside the suite
    lab["world"] = {"formation": {"kind": "grid", "spacing_mm": 50.0}}
    with VirtualBackend(lab_options=lab, notify=lambda text: None) as backend:
        port = backend.lab.wire_listener(5)  # as a lab wires one robot to the PC
        result = calibrate_distance(
            backend,
            5,
            port,
            quiet(tmp_path),
            **PROGRAMS,
            options=DistanceOptions(survey_s=120.0, window_s=5.0),  # 5x on a busy machine
        )
        row = [r.uid for r in backend.lab.robots].index(5)
        image = np.frombuffer(backend.lab.robots[row].eeprom, np.uint8)[None]
        truths = backend.lab.truths
    assert result.survey.sender.size > 500
    assert list(ee.read_table(image, ee.IR_HIGH)[0]) == list(result.tables.high)
    d = np.linspace(33.0, 100.0, 400)
    low, high = truths.readings(d, np.full(d.size, row))
    tables = [np.array(t, float) for t in (result.tables.low, result.tables.high)]
    assert np.sqrt(np.mean((estimate_distance(low, high, *tables) - d) ** 2)) < 2.0


def test_a_listener_whose_neighbours_cannot_spread_over_the_tables_is_refused_first(tmp_path):
    """Robots 200 mm apart: the survey would end without readings below 100 mm, so the
    station names the neighbours and offers placement before it uploads or surveys."""
    sent: list[str] = []
    with robot_backend(UIDS[:4], seed=1, spacing_mm=200.0) as backend:
        backend.on_send = sent.append
        port = backend.wire_listener(2)
        with pytest.raises(NotReady) as error:
            calibrate_distance(backend, 2, port, quiet(tmp_path), **PROGRAMS)
    message = str(error.value)
    assert message.startswith("robot 2's neighbours must spread over 33 to 100 mm")
    assert "robot 1 200 mm" in message and "kilostation place" in message
    assert "none near 33..98 mm" in message
    assert not any(text.startswith("upload") for text in sent)  # nothing measured or sent
    assert not (tmp_path / "lab" / "distance-2.json").exists()


def test_a_sender_out_of_the_ohcs_reach_is_named_and_a_run_again_surveys_anew(tmp_path):
    import json

    notes: list[str] = []
    short = DistanceOptions(survey_s=10.0, write=False)
    record = tmp_path / "lab" / "distance-5.json"
    with robot_backend(UIDS[:9], seed=1, spacing_mm=50.0) as backend:
        backend.reach(UIDS[:8])  # robot 9 never hears the OHC
        port = backend.wire_listener(5)
        with pytest.raises(MeasurementError, match="too few readings"):  # a 10 s survey
            calibrate_distance(backend, 5, port, quiet(tmp_path, notes), **PROGRAMS, options=short)
        kept = json.loads(record.read_text())
        backend.reach(None)  # robot 9 put back under the OHC
        second = calibrate_distance(
            backend, 5, port, quiet(tmp_path, notes), **PROGRAMS, options=short
        )
        again = json.loads(record.read_text())
    assert any("robots 9 do not run the survey program after upload 1 of 3" in n for n in notes)
    assert list(kept["not_running"]) == ["9"]
    assert "after 3 uploads (out of the OHC's reach)" in kept["not_running"]["9"]
    assert 9 not in kept["sender"] and {4, 6} <= set(kept["sender"])  # the others surveyed
    assert "too few readings" in kept["failed"]  # no table: the fit refused the short survey
    # run again: the failed survey is not fitted again but surveyed anew, robot 9 with it
    assert any("distance-5.json: surveying again (its fit failed" in n for n in notes)
    assert again["not_running"] == {} and 9 in again["sender"] and "failed" not in again
    assert not second.survey.not_running and 9 in second.survey.sender  # this time, tables


def test_a_time_scale_too_high_for_the_survey_windows_is_refused_with_the_one_that_works(
    tmp_path,
):
    slow = robot_backend(
        UIDS[:4], seed=1, spacing_mm=50.0, camera_fps=1.0, paced=True, time_scale=8.0
    )
    with slow as backend, pytest.raises(NotReady) as error:
        calibrate_distance(backend, 2, backend.wire_listener(2), quiet(tmp_path), **PROGRAMS)
    found = re.search(
        r"only ([\d.]+) tracked frames per lab s at --time-scale 8; the windows \(2 lab s "
        r"measured\) need 2.5: use --time-scale (\d+) or lower$",
        str(error.value),
    )
    assert found, str(error.value)
    rate, scale = float(found.group(1)), int(found.group(2))
    assert rate <= 1.5 and scale == int(8 * rate / 2.5)  # the frames a wall second gives
    assert not (tmp_path / "lab" / "distance-2.json").exists()  # refused before the survey


def test_the_command_names_the_listeners_neighbours_before_it_surveys(tmp_path, capsys):
    from station.apps.cli import main
    from vision_tracker.roster import Roster

    lab = tmp_path / "lab"
    lab.mkdir()
    Roster.from_tags([1, 2, 3, 4]).save(lab / "roster.toml")
    args = ["calibrate", "distance", str(lab), "--backend", "sim", "--robots", "4"]
    assert main([*args, "--spacing-mm", "200", "--listener", "2"]) == 2
    err = capsys.readouterr().err
    assert "robot 2's neighbours must spread over 33 to 100 mm" in err
    assert "kilostation place will place them" in err and "Traceback" not in err
    assert not (lab / "distance-2.json").exists() and not (lab / "profiles").exists()

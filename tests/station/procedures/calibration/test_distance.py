"""`calibrate distance`: a survey heard by a wired listener recovers its hidden IR tables and
its reception curve, judged by the virtual lab's truths."""

from __future__ import annotations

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

    lab = {"robots": 9, "seed": 2, "time_scale": 10.0}
    lab["world"] = {"formation": {"kind": "grid", "spacing_mm": 50.0}}
    with VirtualBackend(lab_options=lab, notify=lambda text: None) as backend:
        port = backend.lab.wire_listener(5)  # as a lab wires one robot to the PC
        result = calibrate_distance(
            backend, 5, port, quiet(tmp_path), **PROGRAMS, options=DistanceOptions(survey_s=120.0)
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

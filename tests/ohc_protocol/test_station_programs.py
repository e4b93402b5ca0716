"""The calibration and survey programs' messages: round trips, refusals, and the C header."""

from __future__ import annotations

import re

import pytest
from hypothesis import given
from hypothesis import strategies as st

from ohc_protocol import calibration_program as cal
from ohc_protocol import placement_program as place
from ohc_protocol import survey_program as survey
from ohc_protocol.errors import PacketError
from ohc_protocol.messages import Message
from tests.firmware.helpers import FIRMWARE

uids = st.integers(0, 0xFFFE)
sequences = st.integers(0, 255)
byte = st.integers(0, 255)
u16 = st.integers(0, 0xFFFF)

commands = st.one_of(
    st.builds(cal.WriteMotors, uids, sequences, byte, byte, byte, byte),
    st.builds(cal.WriteUid, uids, sequences, st.integers(0, 0xFFFE)),
    st.builds(
        cal.WriteIrTable,
        uids,
        sequences,
        st.sampled_from(["low", "high"]),
        st.integers(0, cal.IR_LAST_START),
        st.tuples(u16, u16),
    ),
    st.builds(cal.MotionCheck, u16, sequences, st.sampled_from(list(cal.CheckMotion)), u16),
    st.builds(cal.Drive, u16, sequences, byte, byte, u16),
    st.builds(cal.StopMotion, u16, sequences),
)


@given(commands)
def test_a_command_survives_the_wire(command):
    raw = command.to_message().to_bytes()
    assert cal.decode_calibration(Message.from_bytes(raw)) == command


def test_the_layout_is_uid_command_sequence_arguments():
    message = cal.WriteMotors(0x1234, 7, 70, 71, 65, 66).to_message()
    assert message.type == cal.CALIBRATION_TYPE
    assert message.data == bytes([0x34, 0x12, 1, 7, 70, 71, 65, 66, 0])


def test_table_entries_travel_high_byte_first_as_in_eeprom():
    message = cal.WriteIrTable(1, 0, "high", 4, (0x0384, 0x0102)).to_message()
    assert message.data[4:] == bytes([4, 0x03, 0x84, 0x01, 0x02])


def test_a_whole_table_is_seven_messages_of_two_entries():
    table = list(range(1000, 986, -1))
    messages = cal.ir_table_messages(9, "low", table, first_sequence=250)
    assert [m.start for m in messages] == [0, 2, 4, 6, 8, 10, 12]
    assert [m.sequence for m in messages] == [250, 251, 252, 253, 254, 255, 0]
    assert [v for m in messages for v in m.entries] == table


@pytest.mark.parametrize(
    "make, words",
    [
        (lambda: cal.WriteMotors(cal.EVERY_ROBOT, 0, 1, 2, 3, 4), "address it by uid"),
        (lambda: cal.WriteUid(3, 0, cal.EVERY_ROBOT), "new uid"),
        (lambda: cal.WriteIrTable(3, 0, "high", 13, (1, 2)), "entry 0..12"),
        (lambda: cal.WriteIrTable(3, 0, "mid", 0, (1, 2)), "'low' or 'high'"),
        (lambda: cal.WriteMotors(3, 256, 1, 2, 3, 4), "sequence"),
        (lambda: cal.WriteMotors(3, 0, 300, 2, 3, 4), "turn_left"),
        (lambda: cal.MotionCheck(3, 0, 9, 10), "motion check"),
        (lambda: cal.Drive(3, 0, 10, 10, 70_000), "duration_ticks"),
        (lambda: cal.ir_table_messages(3, "low", [1] * 13), "14 entries"),
    ],
)
def test_bad_commands_are_refused_by_name(make, words):
    with pytest.raises(PacketError, match=words):
        make()


def test_other_messages_are_not_calibration_commands():
    with pytest.raises(PacketError, match="not a calibration-program message"):
        cal.decode_calibration(Message(bytes(9), 0))
    with pytest.raises(PacketError, match="unknown calibration command 99"):
        cal.decode_calibration(Message(bytes([1, 0, 99]) + bytes(6), cal.CALIBRATION_TYPE))


def test_survey_mode_and_lines():
    message = survey.SurveyMode(0x0102, listen=True).to_message()
    assert message.type == survey.SURVEY_CONTROL_TYPE
    assert message.data[:3] == bytes([0x02, 0x01, survey.MODE_LISTEN])
    reading = survey.SurveyReading(12, 40, -1, 873, 5000)
    assert survey.parse_survey_line("survey 12 40 -1 873 5000\n") == reading
    assert survey.parse_survey_line(survey.survey_line(reading)) == reading
    change = survey.ModeChange(True, 77)
    assert survey.parse_survey_line(survey.mode_line(change)) == change
    assert survey.parse_survey_line("survey-dropped 3") == 3
    assert survey.parse_survey_line("survey 12 -1 873") is None  # the old three-number line
    assert survey.parse_survey_line("garbage") is None
    broadcast = Message(bytes([5, 0, 0x10, 0x02]) + bytes(5), survey.SURVEY_TYPE)
    assert survey.survey_sender(broadcast) == (5, 0x0210)


def header_defines() -> dict[str, int]:
    """The integer #defines of firmware/include/station_messages.h."""
    text = (FIRMWARE / "include" / "station_messages.h").read_text()
    return {
        name: int(value, 0)
        for name, value in re.findall(r"#define (\w+) (0x[0-9A-Fa-f]+|\d+)", text)
    }


def test_the_c_header_and_the_python_side_agree():
    c = header_defines()
    expected = {
        "STATION_EVERY_ROBOT": cal.EVERY_ROBOT,
        "STATION_CALIBRATION_TYPE": cal.CALIBRATION_TYPE,
        "CAL_IR_LAST_START": cal.IR_LAST_START,
        "STATION_SURVEY_TYPE": survey.SURVEY_TYPE,
        "STATION_SURVEY_CONTROL_TYPE": survey.SURVEY_CONTROL_TYPE,
        "SURVEY_BROADCAST": survey.MODE_BROADCAST,
        "SURVEY_LISTEN": survey.MODE_LISTEN,
        "STATION_PLACEMENT_TYPE": place.PLACEMENT_TYPE,
    }
    expected |= {f"PLACE_{m.name}": m.value for m in place.Move}
    expected |= {f"CAL_{c.name}": c.value for c in cal.CalCommand}
    expected |= {f"CAL_{m.name}": m.value for m in cal.CheckMotion}
    assert {name: c[name] for name in expected} == expected


moves = st.one_of(
    st.builds(
        place.PlacementMove,
        uids,
        sequences,
        st.sampled_from([place.Move.FORWARD, place.Move.LEFT, place.Move.RIGHT]),
        st.integers(1, place.TICKS_MAX),
    ),
    st.builds(place.PlacementMove, u16, sequences, st.just(place.Move.STOP)),
)


@given(moves)
def test_a_placement_move_survives_the_wire(move):
    raw = move.to_message().to_bytes()
    assert place.decode_placement(Message.from_bytes(raw)) == move


def test_placement_moves_are_uid_sequence_move_ticks():
    message = place.PlacementMove(0x0203, 9, place.Move.LEFT, 0x0140).to_message()
    assert message.type == place.PLACEMENT_TYPE == 0x43
    assert message.data == bytes([0x03, 0x02, 9, 2, 0x40, 0x01, 0, 0, 0])
    assert place.stop_every_robot(4).to_message().data == bytes([0xFF, 0xFF, 4, 0]) + bytes(5)


@pytest.mark.parametrize(
    "make, words",
    [
        (lambda: place.PlacementMove(cal.EVERY_ROBOT, 0, place.Move.FORWARD, 10), "by uid"),
        (lambda: place.PlacementMove(3, 0, place.Move.FORWARD, 0), "ticks must be 1..65535"),
        (lambda: place.PlacementMove(3, 0, place.Move.RIGHT, 70_000), "ticks must be 1..65535"),
        (lambda: place.PlacementMove(3, 0, 7, 10), "a placement move is one of"),
        (lambda: place.PlacementMove(3, 300, place.Move.LEFT, 10), "sequence"),
        (lambda: place.PlacementMove(3, 0, place.Move.STOP, 5), "a stop takes no ticks"),
        (lambda: place.PlacementMove(-1, 0, place.Move.STOP), "a robot uid"),
    ],
)
def test_bad_placement_moves_are_refused_by_name(make, words):
    with pytest.raises(PacketError, match=words):
        make()


def test_other_messages_are_not_placement_moves():
    with pytest.raises(PacketError, match="not a placement-program message"):
        place.decode_placement(Message(bytes(9), cal.CALIBRATION_TYPE))

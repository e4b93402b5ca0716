"""The station's own C programs in the simulator: calibration writes EEPROM and moves,
survey listens and prints; messages are made by ohc_protocol's encoders, as the station
would send them through the OHC."""

from __future__ import annotations

import numpy as np

from ohc_protocol import calibration_program as cal
from ohc_protocol import kilolib
from ohc_protocol import survey_program as survey
from ohc_protocol.messages import Message
from sim_backend.native import NativeController
from sim_backend.native.thesis import rgb
from sim_backend.programs.builds import FIRMWARE
from tests.sim_backend.native.helpers import robots, sensing

IDLE, MOVING, WRITTEN, REFUSED = rgb(0, 0, 1), rgb(2, 2, 0), rgb(0, 2, 0), rgb(2, 0, 0)
CALIBRATION = (70, 71, 65, 66)
MOTORS = tuple(kilolib.EEPROM_MOTOR_ADDRESSES.values())  # turn left, right, straight left, right


class Lab:
    """Two robots (uids 3 and 4) running the calibration program; the OHC repeats a message."""

    def __init__(self) -> None:
        self.controller = NativeController(FIRMWARE / "calibration.c")
        self.controller.reset(robots([3, 4], calibration=CALIBRATION))
        self.tick = 0

    def send(self, message: Message, ticks: int = 3, to=(0, 1)):
        """Both robots hear ``message`` for ``ticks`` ticks (the OHC repeats it)."""
        inbox = {(0, i): [(message.data, message.type, 40)] for i in to}
        return [self.idle(inbox) for _ in range(ticks)][-1]

    def idle(self, inbox=None):
        action = self.controller.step(self.tick, sensing([[500, 500]], inbox))
        self.tick += 1
        return action

    def eeprom(self, robot: int) -> np.ndarray:
        return self.controller.eeprom[0, robot]


def test_motor_values_are_written_to_kilolibs_addresses_of_the_addressed_robot_only():
    lab = Lab()
    action = lab.send(cal.WriteMotors(3, 1, 80, 81, 75, 76).to_message())
    e = lab.eeprom(0)
    assert [e[a] for a in MOTORS] == [80, 81, 75, 76]
    assert [lab.eeprom(1)[a] for a in MOTORS] == list(CALIBRATION)
    assert list(action.state[0]) == [WRITTEN, IDLE]
    checked = lab.send(cal.MotionCheck(3, 2, cal.CheckMotion.FORWARD, 20).to_message())
    assert tuple(checked.motors[0, 0]) == (75, 76), "the new values apply at once"


def test_a_new_uid_is_stored_and_answered_to():
    lab = Lab()
    lab.send(cal.WriteUid(3, 1, new_uid=0x0209).to_message())
    assert (lab.eeprom(0)[kilolib.EEPROM_UID], lab.eeprom(0)[kilolib.EEPROM_UID + 1]) == (9, 2)
    lab.send(cal.WriteMotors(3, 2, 1, 2, 3, 4).to_message())
    assert lab.eeprom(0)[kilolib.EEPROM_TURN_LEFT] == CALIBRATION[0], "uid 3 is gone"
    lab.send(cal.WriteMotors(0x0209, 3, 1, 2, 3, 4).to_message())
    assert lab.eeprom(0)[kilolib.EEPROM_TURN_LEFT] == 1


def test_distance_tables_are_stored_high_byte_first():
    lab = Lab()
    table = [1000 - 60 * k for k in range(kilolib.EEPROM_IR_TABLE_ENTRIES)]
    for message in cal.ir_table_messages(4, "high", table, first_sequence=10):
        lab.send(message.to_message(), ticks=1)
    stored = lab.eeprom(1)[kilolib.EEPROM_IR_HIGH_GAIN : kilolib.EEPROM_IR_HIGH_GAIN + 28]
    assert [int(stored[2 * k]) << 8 | int(stored[2 * k + 1]) for k in range(len(table))] == table
    assert (
        lab.eeprom(1)[kilolib.EEPROM_IR_LOW_GAIN : kilolib.EEPROM_IR_LOW_GAIN + 28] == 0xFF
    ).all()
    assert (
        lab.eeprom(0)[kilolib.EEPROM_IR_HIGH_GAIN : kilolib.EEPROM_IR_HIGH_GAIN + 28] == 0xFF
    ).all()


def test_a_motion_check_runs_its_duration_once_per_sequence():
    lab = Lab()
    check = cal.MotionCheck(cal.EVERY_ROBOT, 5, cal.CheckMotion.LEFT, 10).to_message()
    action = lab.send(check, ticks=4)
    assert [tuple(m) for m in action.motors[0]] == [(70, 0), (70, 0)]
    assert list(action.state[0]) == [MOVING, MOVING]
    for _ in range(6):  # ticks 4..9: still repeated by the OHC, and not restarted
        action = lab.send(check, ticks=1)
    assert [tuple(m) for m in action.motors[0]] == [(70, 0), (70, 0)]
    action = lab.send(check, ticks=1)  # tick 10: the ten ticks are over
    assert [tuple(m) for m in action.motors[0]] == [(0, 0), (0, 0)]
    assert list(action.state[0]) == [IDLE, IDLE]


def test_drive_and_stop():
    lab = Lab()
    action = lab.send(cal.Drive(4, 1, 50, 60, 500).to_message())
    assert [tuple(m) for m in action.motors[0]] == [(0, 0), (50, 60)]
    action = lab.send(cal.StopMotion(4, 2).to_message())
    assert tuple(action.motors[0, 1]) == (0, 0)


def test_a_broadcast_write_is_refused_by_the_robot_too():
    lab = Lab()
    raw = Message(
        bytes([0xFF, 0xFF, cal.CalCommand.MOTORS, 1, 9, 9, 9, 9, 0]), cal.CALIBRATION_TYPE
    )
    action = lab.send(raw)
    assert list(action.state[0]) == [REFUSED, REFUSED]
    assert lab.eeprom(0)[kilolib.EEPROM_TURN_LEFT] == CALIBRATION[0]
    for _ in range(40):
        action = lab.idle()
    assert list(action.state[0]) == [IDLE, IDLE], "the red light lasts a second"


def test_a_survey_listener_prints_who_it_heard_and_the_readings():
    controller = NativeController(FIRMWARE / "survey.c")
    controller.reset(robots([0, 1, 2]))
    control = survey.SurveyMode(0, listen=True).to_message()
    action = controller.step(0, sensing([[0, 0, 0]], {(0, 0): [(control.data, control.type, 50)]}))
    assert list(action.transmit[0]) == [False, True, True]
    marks = [survey.parse_survey_line(line.text) for line in controller.debug_output()]
    assert marks == [survey.ModeChange(True, 0)]  # the listener says when it began
    heard = []
    for sender, mm in ((1, 45), (2, 61)):
        payload = bytes([sender, 0, 7 * sender, 0])  # uid, counter
        heard.append((payload, survey.SURVEY_TYPE, mm))
    controller.step(1, sensing([[0, 0, 0]], {(0, 0): heard, (0, 1): heard[1:]}))
    lines = controller.debug_output()
    assert {(line.run, line.robot, line.tick) for line in lines} == {(0, 0, 1)}
    readings = [survey.parse_survey_line(t) for line in lines for t in line.text.splitlines()]
    assert readings == [
        survey.SurveyReading(1, 7, 45, 45, 1),
        survey.SurveyReading(2, 14, 61, 61, 1),
    ]


def test_survey_robots_count_their_broadcasts():
    controller = NativeController(FIRMWARE / "survey.c")
    described = robots([7, 8])
    controller.reset(
        type(described)(
            described.uid, described.calibration, described.rngs, np.zeros((1, 2), np.int64), 4
        )
    )
    messages = []
    for tick in range(12):
        action = controller.step(tick, sensing([[0, 0]]))
        if action.transmit[0, 0] and (tick + 1) % 4 == 0:
            messages.append(Message(bytes(action.message[0, 0]), int(action.message_type[0, 0])))
    assert [survey.survey_sender(m) for m in messages] == [(7, 0), (7, 1), (7, 2)]

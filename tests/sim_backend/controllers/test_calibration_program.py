"""The calibration program on virtual robots: addressed EEPROM writes and motion checks,
reached through the OHC's user messages as the C program is."""

import numpy as np

from ohc_protocol import kilolib
from ohc_protocol.calibration_program import (
    EVERY_ROBOT,
    CheckMotion,
    Drive,
    MotionCheck,
    StopMotion,
    WriteMotors,
    WriteUid,
    ir_table_messages,
)
from ohc_protocol.messages import Message, MessageType
from sim_backend.programs import builtin_registry
from sim_backend.virtual_lab import eeprom as ee
from sim_backend.virtual_lab.live import LiveWorld
from sim_backend.virtual_lab.swarm import Swarm
from sim_backend.virtual_lab.truths import draw_truths
from sim_backend.world.config import WorldConfig

REGISTRY = builtin_registry()
UIDS = [3, 8, 12, 20]
SPREAD_OUT = WorldConfig(formation={"kind": "grid", "spacing_mm": 150.0})
EVERYONE = np.ones(len(UIDS), bool)


class Rig:
    """A physical live world running the calibration program; messages as the OHC repeats them."""

    def __init__(self, seed: int = 1) -> None:
        swarm = Swarm(np.array(UIDS), np.random.default_rng(seed), 8.0)
        truths = draw_truths(swarm.motor_values, seed)
        self.live = LiveWorld(SPREAD_OUT, UIDS, REGISTRY, truths=truths, seed=seed, swarm=swarm)
        image = REGISTRY.get("calibration").program.padded()
        swarm.flash[:, : len(image)] = np.frombuffer(image, np.uint8)
        swarm.program_pages[:] = len(image) // 128
        self.t = 0.0
        self.send(Message.command(MessageType.RUN), 0.2)

    def send(self, message: Message, duration_s: float = 0.1) -> None:
        """Repeat ``message`` every 10 ms for ``duration_s``, as the OHC does."""
        raw = message.to_bytes()
        for _ in range(round(duration_s / 0.01)):
            self.live.receive(raw, EVERYONE, self.t)
            self.t += 0.01

    def wait(self, seconds: float) -> None:
        self.t += seconds
        self.live.advance_to(self.t)

    def eeprom(self, row: int) -> np.ndarray:
        return self.live.swarm.eeprom[row]


def test_motors_go_to_the_addressed_robot_only_and_into_its_eeprom():
    rig = Rig()
    before = rig.live.swarm.eeprom.copy()
    rig.send(WriteMotors(8, 1, 71, 72, 63, 64).to_message())
    rig.wait(0.1)
    image = rig.eeprom(1)
    assert [image[a] for a in kilolib.EEPROM_MOTOR_ADDRESSES.values()] == [71, 72, 63, 64]
    others = [0, 2, 3]
    assert np.array_equal(rig.live.swarm.eeprom[others], before[others])
    changed = np.flatnonzero(image != before[1])
    assert set(changed) <= set(kilolib.EEPROM_MOTOR_ADDRESSES.values())


def test_a_write_to_every_robot_is_refused_as_the_c_program_refuses_it():
    rig = Rig()
    before = rig.live.swarm.eeprom.copy()
    data = WriteMotors(8, 1, 71, 72, 63, 64).to_message().data
    forged = Message(bytes([0xFF, 0xFF]) + data[2:], 0x40)  # MOTORS to EVERY_ROBOT
    rig.send(forged)
    rig.wait(0.1)
    assert np.array_equal(rig.live.swarm.eeprom, before)


def test_uid_and_distance_tables_are_written_where_kilolib_reads_them():
    rig = Rig()
    table = [1000 - 60 * i for i in range(14)]
    for message in ir_table_messages(12, "high", table, first_sequence=5):
        rig.send(message.to_message())
    rig.send(WriteUid(12, 40, new_uid=77).to_message())
    rig.wait(0.1)
    row = UIDS.index(12)
    assert list(ee.read_table(rig.live.swarm.eeprom[row : row + 1], ee.IR_HIGH)[0]) == table
    assert ee.read_uid(rig.live.swarm.eeprom[row : row + 1])[0] == 77
    rig.send(WriteMotors(77, 41, 70, 70, 60, 60).to_message())  # it answers to its new uid
    rig.wait(0.1)
    assert rig.eeprom(row)[kilolib.EEPROM_TURN_LEFT] == 70


def test_motion_checks_move_every_robot_with_its_own_values_for_the_ticks_asked():
    rig = Rig()
    truths = rig.live.truths.motor_table
    # Values that give every robot effect 1 on its left motor, written robot by robot.
    left = np.rint(truths[:, 0] + truths[:, 2]).astype(int)
    for k, uid in enumerate(UIDS):
        rig.send(WriteMotors(uid, k, int(left[k]), 0, 0, 0).to_message())
    start = rig.live.poses()[2]
    rig.send(MotionCheck(EVERY_ROBOT, 9, CheckMotion.LEFT, 62).to_message())
    rig.wait(3.0)  # 62 ticks of turning, then still
    turned = np.angle(np.exp(1j * (rig.live.poses()[2] - start)))
    expected = truths[:, 4] * ((left - truths[:, 0]) / truths[:, 2]) * 62
    assert np.allclose(turned, expected, rtol=0.05)
    rig.send(Drive(EVERY_ROBOT, 10, 0, 0, 10).to_message())  # a drive at 0 moves nothing
    still = rig.live.poses()
    rig.wait(1.0)
    assert all(np.array_equal(a, b) for a, b in zip(still, rig.live.poses(), strict=True))


def test_a_command_repeated_by_the_ohc_acts_once_and_stop_ends_a_motion():
    rig = Rig()
    value = 75
    start = rig.live.poses()
    rig.send(Drive(EVERY_ROBOT, 1, value, value, 15).to_message(), 2.0)  # repeated for 2 s
    after_repeats = rig.live.poses()
    rig.wait(1.0)
    assert all(np.array_equal(a, b) for a, b in zip(after_repeats, rig.live.poses(), strict=True))
    moved = np.hypot(after_repeats[0] - start[0], after_repeats[1] - start[1])
    speed = rig.live.truths.straight_mm_s / 31  # mm per tick at effect 1
    assert (moved < 20 * speed * 2.0).all() and (moved > 0).all()  # 15 ticks, not 2 s
    rig.send(Drive(EVERY_ROBOT, 2, value, value, 31 * 60).to_message())
    rig.wait(1.0)
    rig.send(StopMotion(EVERY_ROBOT, 3).to_message())
    stopped = rig.live.poses()
    rig.wait(1.0)
    assert all(np.array_equal(a, b) for a, b in zip(stopped, rig.live.poses(), strict=True))

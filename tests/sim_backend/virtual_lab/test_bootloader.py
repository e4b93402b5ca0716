"""The robots' bootloader and state machine, applied directly to a swarm's arrays."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_backend.virtual_lab import messages as m
from sim_backend.virtual_lab.swarm import Swarm


def swarm(n=3, **kwargs):
    return Swarm(np.arange(1, n + 1), np.random.default_rng(0), wake_interval_s=8.0, **kwargs)


def msg(msg_type, data=b""):
    return m.ir_message(data.ljust(9, b"\x00"), msg_type)


def page_parts(page: int, content: bytes) -> list[bytes]:
    """The 22 parts the OHC sends for one page (word offset = byte offset / 2)."""
    padded = content.ljust(132, b"\x00")
    return [msg(0x81, bytes([page, i // 2]) + padded[i : i + 6]) for i in range(0, 128, 6)]


ALL = np.ones(3, dtype=bool)


def everyone(s, message, t=0.0):
    s.receive(message, ALL, t)


def test_page_written_when_all_22_parts_arrive_and_program_starts():
    s = swarm()
    everyone(s, msg(m.MSG_BOOT))
    assert list(s.state) == [7, 7, 7]
    everyone(s, msg(m.MSG_BOOTPGM_SIZE, b"\x02"))
    pages = [bytes(range(128)), bytes(range(128, 256))]
    for part in page_parts(0, pages[0]):
        everyone(s, part)
    assert s.boot.written[:, 0].all() and not s.boot.written[:, 1].any()
    assert (s.state == 7).all()
    for part in page_parts(1, pages[1]):
        everyone(s, part)
    assert (s.state == 1).all()  # the new program starts: IDLE, waiting for RUN
    assert bytes(s.flash[0, :256]) == pages[0] + pages[1]
    assert (s.program_pages == 2).all() and s.boot_completed.all()


def test_a_missed_part_is_not_kept_across_a_page_change():
    s = swarm()
    everyone(s, msg(m.MSG_BOOT))
    everyone(s, msg(m.MSG_BOOTPGM_SIZE, b"\x02"))
    parts = page_parts(0, bytes([7]) * 128)
    miss = np.array([True, False, True])
    for k, part in enumerate(parts):
        s.receive(part, ALL if k != 5 else miss, 0.0)
    assert list(s.boot.written[:, 0]) == [True, False, True]
    for part in page_parts(1, bytes(128)):
        everyone(s, part)
    # Second pass: robot 1 gets 21 parts of page 0 again, missing another one -> still not written.
    for k, part in enumerate(parts):
        s.receive(part, ALL if k != 9 else miss, 0.0)
    assert not s.boot.written[1, 0]
    assert s.state[1] == 7 and (s.state[[0, 2]] == 1).all()
    for part in page_parts(1, bytes(128)) + parts:  # third pass, page 1 in between as usual
        everyone(s, part)
    assert s.state[1] == 1 and bytes(s.flash[1, :128]) == bytes([7]) * 128


def test_single_page_program_carries_the_counter_over_a_pass_like_the_robot():
    # kilolib counts bytes per page address; with no other page in between, 21 parts of
    # pass one plus the first part of pass two reach 128 bytes and the page is written
    # with the part that was never received left stale (zero), as on the robot.
    s = swarm(1)
    one = np.ones(1, dtype=bool)
    s.receive(msg(m.MSG_BOOT), one, 0.0)
    s.receive(msg(m.MSG_BOOTPGM_SIZE, b"\x01"), one, 0.0)
    parts = page_parts(0, bytes([0xAB]) * 128)
    for k, part in enumerate(parts):
        if k != 4:
            s.receive(part, one, 0.0)
    s.receive(msg(m.MSG_BOOTPGM_SIZE, b"\x01"), one, 0.0)
    s.receive(parts[0], one, 0.0)
    assert s.state[0] == 1
    written = bytes(s.flash[0, :128])
    assert written[24:30] == bytes(6) and written[:24] == bytes([0xAB]) * 24


def test_stray_message_returns_to_old_program_only_before_a_page_is_written():
    s = swarm(2, initial_image=bytes([1, 2, 3]) * 100)
    everyone2 = np.ones(2, dtype=bool)
    s.receive(msg(m.MSG_BOOT), everyone2, 0.0)
    for part in page_parts(0, bytes(128)):
        s.receive(part, np.array([True, False]), 0.0)
    s.receive(msg(m.MSG_RUN), everyone2, 0.0)
    assert list(s.state) == [7, 1]  # robot 0 wrote a page: stays; robot 1 back in IDLE
    assert bytes(s.flash[1, :300]) == bytes([1, 2, 3]) * 100 and s.program_pages[1] == 3
    s.receive(msg(m.MSG_RUN), everyone2, 0.0)
    assert s.state[1] == 3  # the next RUN reaches the old program


def test_boot_restarts_the_bootloader():
    s = swarm(1)
    one = np.ones(1, dtype=bool)
    s.receive(msg(m.MSG_BOOT), one, 0.0)
    s.receive(msg(m.MSG_BOOTPGM_SIZE, b"\x02"), one, 0.0)
    for part in page_parts(0, bytes(128)):
        s.receive(part, one, 0.0)
    assert s.boot.page_count[0] == 1
    s.receive(msg(m.MSG_BOOT), one, 0.0)
    assert s.boot.page_count[0] == 0 and not s.boot.written.any() and s.boot.page_total[0] == 220


def test_readuid_turns_robots_whose_uid_has_the_bit():
    s = swarm(3)  # uids 1, 2, 3
    everyone(s, msg(m.MSG_READUID, bytes([1])))
    assert (s.state == 6).all()
    assert list(s.motion) == [0, 1, 1]
    assert [tuple(x) for x in s.motors()] == [
        (0, 0),
        (s.motor_values[1, 0], 0),
        (s.motor_values[2, 0], 0),
    ]


def test_bad_crc_is_ignored():
    s = swarm()
    bad = bytearray(msg(m.MSG_RUN))
    bad[10] ^= 1
    everyone(s, bytes(bad))
    assert (s.state == 1).all()


def test_calibration_save_only_after_a_test():
    s = swarm()
    before = s.eeprom.copy()
    everyone(s, msg(m.MSG_CALIB, bytes([0])))
    assert (s.eeprom == before).all() and (s.state == 1).all()
    everyone(s, msg(m.MSG_CALIB, bytes([2, 0, 0, 70])))
    assert (s.state == 6).all() and (s.motors()[:, 0] == 70).all()
    everyone(s, msg(m.MSG_CALIB, bytes([4, 0, 0, 0, 0, 61, 63])))
    assert (s.motors() == [61, 63]).all()
    everyone(s, msg(m.MSG_CALIB, bytes([1, 0x34, 0x12])))
    everyone(s, msg(m.MSG_CALIB, bytes([0])))
    assert (s.state == 1).all()
    assert (s.eeprom[:, 0x05] == 70).all() and (s.eeprom[:, 0x0C] == 61).all()
    assert (s.eeprom[:, 0x14] == 63).all()
    assert (s.eeprom[:, 0xB0] == 0x34).all() and (s.eeprom[:, 0xB1] == 0x12).all()
    changed = np.flatnonzero((s.eeprom != before).any(axis=0))
    assert set(changed) <= {0x05, 0x0C, 0x14, 0xB0, 0xB1}
    everyone(s, msg(m.MSG_RESET))
    assert (s.uid == 0x1234).all() and (s.motor_values[:, 0] == 70).all()


# A Gymnasium-style check: the vectorised swarm behaves exactly like robots taken one by one.
MESSAGE_TYPES = [0x00, 0x01, 0x80, 0x82, 0x83, 0x84, 0x85, 0x86, 0x87, 0x88, 0x89, 0x8A]
message_strategy = st.one_of(
    st.tuples(st.sampled_from(MESSAGE_TYPES), st.binary(min_size=9, max_size=9)),
    st.tuples(
        st.just(0x81),
        st.tuples(st.integers(0, 3), st.integers(0, 21)).map(
            lambda pk: bytes([pk[0], 3 * pk[1]]) + bytes([pk[0] * 16 + pk[1]] * 7)
        ),
    ),
)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(message_strategy, st.lists(st.booleans(), min_size=4, max_size=4)), max_size=60
    )
)
def test_vectorised_swarm_equals_robots_one_by_one(steps):
    n = 4
    whole = swarm(n)
    singles = [Swarm(np.array([i + 1]), np.random.default_rng(0), 8.0) for i in range(n)]
    for i, single in enumerate(singles):  # same factory data as the whole swarm's row i
        single.eeprom[:] = whole.eeprom[i]
        single.start_program(np.ones(1, dtype=bool))
    for k, ((msg_type, data), heard) in enumerate(steps):
        message = m.ir_message(data, msg_type)
        whole.receive(message, np.array(heard), float(k))
        whole.step(float(k), carrier=True)
        for i, single in enumerate(singles):
            single.receive(message, np.array([heard[i]]), float(k))
            single.step(float(k), carrier=True)
    for i, single in enumerate(singles):
        for name in ("state", "uid", "motor_values", "motion", "eeprom", "flash", "setup_runs"):
            assert (getattr(whole, name)[i] == getattr(single, name)[0]).all(), name
        assert (whole.boot.written[i] == single.boot.written[0]).all()
        assert (whole.motors()[i] == single.motors()[0]).all()

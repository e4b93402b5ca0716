"""The virtual OHC end to end: plain pyserial on its pty, bytes built here from the spec."""

import os
import time

import numpy as np
import pytest
import serial

from ohc_protocol.crc import message_crc
from sim_backend.virtual_lab.ohc import VirtualOHC

from .test_framing import RUN_FROM_SPEC
from .wire import BOOTPAGE, command, open_port, packet, upload

STOP = packet(0)
LEDTOGGLE = packet(1)
FORWARDRAWMSG, GPSFRAME, FORWARDMSGSINGLE = 3, 5, 6
BOOT, RESET, SLEEP, WAKEUP, CHARGE, VOLTAGE, RUN, CALIB = (
    0x80, 0x83, 0x84, 0x85, 0x86, 0x87, 0x88, 0x8A,
)  # fmt: skip


def all_in(state):
    return lambda lab: all(r.state == state for r in lab.robots)


@pytest.fixture
def lab():
    with VirtualOHC(robots=12, ir_loss=0.05, seed=3, wake_interval_s=0.4) as lab:
        yield lab


@pytest.fixture
def port(lab):
    with open_port(lab.port) as port:
        yield port


def broadcast(lab, port, frame, state, timeout_s=2.0, until=None):
    """Send a repeating command until every robot is in ``state`` (and ``until``), then STOP."""
    port.write(frame)
    done = all_in(state) if until is None else lambda lab: all_in(state)(lab) and until(lab)
    reached = lab.wait_until(done, timeout_s)
    port.write(STOP)
    return reached


def test_fresh_swarm_is_idle_with_factory_calibration(lab):
    assert lab.status()["states"] == {"IDLE": 12}
    assert [r.uid for r in lab.robots] == list(range(1, 13))
    for robot in lab.robots:
        cal = robot.calibration
        assert 60 <= cal["turn_left"] <= 75 and 2 <= cal["turn_left"] - cal["straight_left"] <= 10
        assert cal == robot.saved_calibration and len(robot.flash) == 0x7000
        assert robot.led == (0, 3, 0)


def test_spec_run_vector_starts_every_robot_and_stop_ends_the_broadcast(lab, port):
    port.write(RUN_FROM_SPEC)
    assert lab.wait_until(all_in("RUNNING"), 2.0)
    assert lab.status()["ohc"]["broadcast"] == "RUN"
    port.write(STOP)
    assert lab.wait_until(lambda lab: lab.status()["ohc"]["broadcast"] is None, 1.0)
    sent = lab.status()["ohc"]["ir_messages"]
    time.sleep(0.1)
    assert lab.status()["ohc"]["ir_messages"] == sent  # nothing repeats after STOP
    assert all(r.setup_runs == 1 for r in lab.robots)


def test_garbage_between_packets_is_skipped(lab, port):
    junk = np.random.default_rng(5).integers(0, 256, 700, dtype=np.uint8).tobytes()
    port.write(junk + command(VOLTAGE) + junk[:133])
    assert lab.wait_until(all_in("BATTERY"), 2.0)
    port.write(junk[:50] + STOP)
    assert lab.wait_until(lambda lab: lab.status()["ohc"]["broadcast"] is None, 1.0)
    for robot in lab.robots:
        v = robot.voltage
        want = (
            (0, 3, 0) if v > 682 else (0, 0, 3) if v > 648 else (3, 3, 0) if v > 614 else (3, 0, 0)
        )
        assert robot.led == want


def test_packet_with_a_flipped_byte_is_dropped(lab, port):
    bad = bytearray(command(RUN))
    bad[11] ^= 0x01
    port.write(bytes(bad) + bytes(200))
    assert lab.wait_until(lambda lab: lab.status()["ohc"]["bytes_received"] == 332, 2.0)
    time.sleep(0.05)
    status = lab.status()
    assert status["states"] == {"IDLE": 12} and status["ohc"]["packets"] == {}
    assert status["ohc"]["unknown_packets"] == 0  # no window at all was accepted


def test_pause_resumes_without_setup_and_reset_runs_setup_again(lab, port):
    assert broadcast(lab, port, command(RUN), "RUNNING")
    assert broadcast(lab, port, command(WAKEUP), "IDLE")  # kilogui's Pause
    assert broadcast(lab, port, command(RUN), "RUNNING")
    assert all(r.setup_runs == 1 for r in lab.robots)
    assert broadcast(lab, port, command(RESET), "IDLE")
    assert all(r.setup_runs == 0 for r in lab.robots)
    assert broadcast(lab, port, command(RUN), "RUNNING")
    assert all(r.setup_runs == 1 for r in lab.robots)


def test_voltage_charge_and_sleep_set_their_states(lab, port):
    assert broadcast(lab, port, command(VOLTAGE), "BATTERY")
    assert broadcast(lab, port, command(CHARGE), "CHARGING")
    assert broadcast(lab, port, command(SLEEP), "SLEEPING")
    assert all(r.led == (0, 0, 0) for r in lab.robots)


def test_sleeping_robots_hear_only_at_their_wake_ups():
    lab = VirtualOHC(robots=12, ir_loss=0.05, seed=3, wake_interval_s=1.0)
    with lab, open_port(lab.port) as port:
        first_asleep = time.monotonic()  # no robot sleeps before this, none wakes before +1 s
        assert broadcast(lab, port, command(SLEEP), "SLEEPING")
        port.write(command(WAKEUP))  # much shorter than the wake interval: nobody listens
        time.sleep(0.1)
        port.write(STOP)
        time.sleep(0.05)
        if time.monotonic() - first_asleep < 0.9:  # (a stalled machine could reach a wake-up)
            assert lab.status()["states"] == {"SLEEPING": 12}
        port.write(command(WAKEUP))  # longer than the wake interval: everyone wakes
        assert lab.wait_until(all_in("IDLE"), 2.5)
        port.write(STOP)


def test_calibration_applies_values_and_save_writes_eeprom(lab, port):
    port.write(command(CALIB, bytes([0])))  # SAVE before any test: ignored
    assert lab.wait_until(lambda lab: lab.status()["ohc"]["ir_messages"] >= 10, 2.0)
    assert lab.status()["states"] == {"IDLE": 12}
    assert broadcast(lab, port, command(CALIB, bytes([2, 0, 0, 71])), "MOVING")
    assert all(r.motors == (71, 0) and r.motion == "LEFT" for r in lab.robots)
    straight = command(CALIB, bytes([4, 0, 0, 0, 0, 64, 66]))
    assert broadcast(
        lab,
        port,
        straight,
        "MOVING",
        until=lambda lab: all(r.motors == (64, 66) for r in lab.robots),
    )
    saved_before = [r.saved_calibration for r in lab.robots]
    assert all(s["turn_left"] != 71 or s["straight_left"] != 64 for s in saved_before)
    assert broadcast(lab, port, command(CALIB, bytes([0])), "IDLE")
    for robot in lab.robots:
        saved = robot.saved_calibration
        assert (saved["turn_left"], saved["straight_left"], saved["straight_right"]) == (71, 64, 66)
        assert robot.eeprom[0x05] == 71 and robot.eeprom[0x0C] == 64 and robot.eeprom[0x14] == 66


def test_gps_frame_reaches_the_robot_it_names(port):
    with VirtualOHC(robots=4, ir_loss=0.0, seed=1) as lab, open_port(lab.port) as port:
        entries = (2).to_bytes(2, "little") + (-150).to_bytes(2, "little", signed=True)
        entries += (320).to_bytes(2, "little", signed=True) + bytes([0xF0, 0])
        entries += (4).to_bytes(2, "little") + bytes([1, 0, 2, 0, 3, 0])
        port.write(packet(GPSFRAME, entries))
        assert lab.wait_until(lambda lab: lab.robot(4).last_gps is not None, 1.0)
        assert lab.robot(2).last_gps == {"id": 2, "x": -150, "y": 320, "theta": -16}
        assert lab.robot(4).last_gps == {"id": 4, "x": 1, "y": 2, "theta": 3}
        assert lab.robot(1).last_gps is None
        assert lab.robot(1).messages_received == 2 and lab.robot(1).last_message[0] == 1


def test_single_user_message_led_toggle_and_raw_message_crc():
    with VirtualOHC(robots=3, ir_loss=0.0, seed=1) as lab, open_port(lab.port) as port:
        port.write(packet(FORWARDMSGSINGLE, b"hello, k!" + bytes([7])))
        assert lab.wait_until(lambda lab: all(r.messages_received == 1 for r in lab.robots), 1.0)
        assert lab.robots[0].last_message == (7, b"hello, k!")
        time.sleep(0.05)
        assert all(r.messages_received == 1 for r in lab.robots)  # sent once, not repeated
        port.write(LEDTOGGLE)
        assert lab.wait_until(lambda lab: lab.status()["ohc"]["led"], 1.0)
        data = bytes(9)
        crc = message_crc(data, RUN)
        port.write(packet(FORWARDRAWMSG, data + bytes([RUN, crc & 0xFF, (crc >> 8) ^ 1])))
        sent = lab.status()["ohc"]["ir_messages"]
        assert lab.wait_until(lambda lab: lab.status()["ohc"]["ir_messages"] >= sent + 10, 2.0)
        assert lab.status()["states"] == {"IDLE": 3}  # a wrong CRC: robots discard it
        port.write(packet(FORWARDRAWMSG, data + bytes([RUN, crc & 0xFF, crc >> 8])))
        assert lab.wait_until(all_in("RUNNING"), 1.0)
        port.write(STOP)


def test_paced_upload_reaches_every_robot_at_five_percent_loss():
    image = np.random.default_rng(9).integers(0, 256, 4 * 128 - 17, dtype=np.uint8).tobytes()
    lab = VirtualOHC(robots=30, ir_loss=0.05, seed=2, page_busy_s=0.02)
    with lab, open_port(lab.port) as port:
        assert broadcast(lab, port, command(BOOT), "BOOTLOADER")
        passes = 0
        while passes < 60 and lab.status()["upload"]["completed"] < 30:
            upload(port, image, passes=1, pace_s=0.05)
            passes += 1
        port.write(STOP)
        status = lab.status()
        assert passes > 1  # 5% loss per part: a page reaches a robot whole about 1 time in 3
        assert status["upload"]["completed"] == 30
        assert status["upload"]["pages_written"] == status["upload"]["pages_needed"] == 120
        for robot in lab.robots:
            assert robot.state == "IDLE" and robot.program_pages == 4
            assert robot.flash[: len(image)] == image
            assert robot.flash[len(image) : 512] == bytes(17)  # the host pads the last page
            assert robot.pages_written == {0, 1, 2, 3}
        assert len({r.program_hash for r in lab.robots}) == 1
        assert broadcast(lab, port, command(RUN), "RUNNING")


def test_unpaced_pages_are_lost_like_on_the_hardware():
    image = bytes(range(256)) * 2
    with VirtualOHC(robots=10, ir_loss=0.0, seed=2) as lab, open_port(lab.port) as port:
        assert broadcast(lab, port, command(BOOT), "BOOTLOADER")
        time.sleep(0.05)
        pages = [packet(BOOTPAGE, bytes([n]) + image[n * 128 : (n + 1) * 128]) for n in range(4)]
        port.write(b"".join([command(0x82, b"\x04"), *pages] * 3))  # three passes, no pacing
        time.sleep(0.5)
        port.write(STOP)
        time.sleep(0.05)
        status = lab.status()
        assert status["ohc"]["bytes_lost"] > 0
        assert status["upload"]["completed"] == 0 and status["states"] == {"BOOTLOADER": 10}
        assert all(len(r.pages_written) < 4 for r in lab.robots)


def test_close_makes_the_port_vanish():
    lab = VirtualOHC(robots=2)
    port = open_port(lab.port)
    lab.close()
    lab.close()  # idempotent
    with pytest.raises(serial.SerialException):
        port.write(STOP)
    port.close()
    # (Not checked: that the path is gone. Another process may get the same pty number at once.)


def test_bad_options_name_the_option():
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match="ir_loss"):
        VirtualOHC(robots=3, ir_loss=1.5)
    with pytest.raises(ValidationError, match="uids"):
        VirtualOHC(robots=3, uids=[1, 1, 2])


def test_a_failed_service_thread_is_reported():
    from sim_backend.errors import LabFailedError

    with VirtualOHC(robots=2) as lab:
        os.close(lab._pty.master)  # the pty goes away under the running OHC
        with pytest.raises(LabFailedError, match="stopped"):
            lab.wait_until(lambda lab: False, 1.0)
        lab._pty.master = os.open(os.devnull, os.O_RDONLY)  # let close() close something


def test_bytes_written_during_a_page_are_counted_lost():
    with VirtualOHC(robots=3, ir_loss=0.0, seed=1) as lab, open_port(lab.port) as port:
        page = packet(BOOTPAGE, bytes(129))
        port.write(command(BOOT) + page + page + page)  # two pages fall in the first's busy time
        # status() counts bytes once read: wait for all of them (the kernel hands them over
        # asynchronously), then the counters are final.
        assert lab.wait_until(lambda lab: lab.status()["ohc"]["bytes_received"] == 4 * 132, 2.0)
        status = lab.status()["ohc"]
        assert status["bytes_lost"] == 2 * 132 - 2  # two bytes wait in the UART FIFO
        assert status["packets"] == {"FORWARDMSG": 1, "BOOTPAGE": 1}


def test_a_port_set_to_the_wrong_baud_rate_reaches_nobody():
    with VirtualOHC(robots=3, ir_loss=0.0, seed=1) as lab:
        with serial.Serial(lab.port, 19200, timeout=0.1) as slow:
            slow.write(command(RUN))
            assert lab.wait_until(lambda lab: lab.status()["ohc"]["bytes_garbled"] == 132, 2.0)
        status = lab.status()
        assert status["ohc"]["wrong_baud"] == 19200 and status["ohc"]["packets"] == {}
        assert status["states"] == {"IDLE": 3}
        with open_port(lab.port) as port:  # the same bytes at 38400 work
            port.write(command(RUN))
            assert lab.wait_until(all_in("RUNNING"), 2.0)
            port.write(STOP)

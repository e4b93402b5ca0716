"""The OHC link and `kilostation ohc` against the virtual OHC: real pty, real bytes, virtual robots."""

import select
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from intelhex import IntelHex

from ohc_protocol.link import OHCLink
from ohc_protocol.program import load_hex
from ohc_protocol.upload import UploadConfig, upload
from station.apps.cli import main

virtual_ohc = pytest.importorskip(
    "sim_backend.virtual_lab.ohc", reason="the virtual OHC (sim_backend.virtual_lab) is not there"
)
VirtualOHC = virtual_ohc.VirtualOHC


def hex_program(path, pages: int, seed: int = 3):
    """Write a real Intel-HEX file of ``pages`` pages (last one partial) and load it back."""
    data = bytes((seed * 31 + 17 * i) % 256 for i in range(pages * 128 - 40))
    hexfile = IntelHex()
    hexfile.frombytes(data, offset=0)
    hexfile.write_hex_file(str(path))
    return load_hex(path)


def holds(robot, program) -> bool:
    """The robot runs the program: every page written, exact bytes in flash, waiting in IDLE."""
    image = program.padded()
    return (
        robot.state == "IDLE"
        and robot.program_pages == program.page_count
        and robot.flash[: len(image)] == image
    )


def test_upload_to_30_robots_at_5_percent_ir_loss(tmp_path):
    program = hex_program(tmp_path / "prog.hex", pages=2)
    with VirtualOHC(robots=30, ir_loss=0.05, seed=1) as lab:

        def everyone_done() -> bool:
            return all(holds(robot, program) for robot in lab.robots)

        with OHCLink(lab.port) as link:
            report = upload(
                link, program, UploadConfig(passes=60, bootload_s=0.3), cancel=everyone_done
            )
        assert report.ended_by == "cancel", (
            f"not every robot programmed in {report.passes_completed} passes"
        )
        assert lab.wait_until(lambda lab: lab.status()["ohc"]["broadcast"] is None, 2.0)
        assert all(holds(robot, program) for robot in lab.robots)


def test_sending_without_pacing_loses_pages(tmp_path):
    program = hex_program(tmp_path / "prog.hex", pages=4)
    with VirtualOHC(robots=5, ir_loss=0.0, seed=2) as lab, OHCLink(lab.port) as link:
        upload(link, program, UploadConfig(packet_gap_s=0.0, passes=1, bootload_s=0.2))
        written = link.packets_sent * 132
        assert lab.wait_until(lambda lab: lab.status()["ohc"]["bytes_received"] >= written, 2.0)
        assert lab.wait_until(lambda lab: lab.status()["ohc"]["broadcast"] is None, 2.0)
        assert lab.status()["ohc"]["bytes_lost"] > 0
        assert not any(holds(robot, program) for robot in lab.robots)
        # The same single pass at the OHC's pacing programs everyone.
        upload(link, program, UploadConfig(passes=1, bootload_s=0.0))
        assert lab.wait_until(lambda lab: all(holds(r, program) for r in lab.robots), 2.0)


def test_cli_upload_programs_the_virtual_swarm(tmp_path, capsys):
    program = hex_program(tmp_path / "blink.hex", pages=2)
    with VirtualOHC(robots=10, ir_loss=0.0, seed=4) as lab:
        argv = ["ohc", "upload", str(tmp_path / "blink.hex"), "--port", lab.port, "--passes", "1"]
        assert main([*argv, "--bootload-s", "0.3"]) == 0
        assert lab.wait_until(lambda lab: all(holds(r, program) for r in lab.robots), 2.0)
        assert lab.status()["ohc"]["broadcast"] is None
    assert "1 complete passes" in capsys.readouterr().out


def ohc(lab, *argv: str) -> int:
    """Run one `kilostation ohc` command on the lab's port with a short broadcast."""
    duration = [] if argv[0] in ("stop", "led") or "--duration" in argv else ["--duration", "0.15"]
    return main(["ohc", *argv, "--port", lab.port, *duration])


def all_in(lab, state: str) -> bool:
    return lab.wait_until(lambda lab: set(lab.states()) == {state}, 1.0)


def test_each_command_changes_the_robots_as_kilolib_does(capsys):
    with VirtualOHC(robots=8, ir_loss=0.0, seed=5, wake_interval_s=0.3) as lab:
        assert all_in(lab, "IDLE")
        assert ohc(lab, "run") == 0 and all_in(lab, "RUNNING")
        assert ohc(lab, "pause") == 0 and all_in(lab, "IDLE")
        assert ohc(lab, "run") == 0 and all_in(lab, "RUNNING")
        assert all(robot.setup_runs == 1 for robot in lab.robots)  # pause then RUN resumes loop()
        assert ohc(lab, "voltage") == 0 and all_in(lab, "BATTERY")
        assert ohc(lab, "charge") == 0 and all_in(lab, "CHARGING")
        assert ohc(lab, "sleep") == 0 and all_in(lab, "SLEEPING")
        # Sleeping robots listen once per wake interval (0.3 s here): WAKEUP must outlast it.
        assert ohc(lab, "wakeup", "--duration", "0.5") == 0 and all_in(lab, "IDLE")
        assert ohc(lab, "reset") == 0 and all_in(lab, "IDLE")

        assert ohc(lab, "bootload") == 0 and all_in(lab, "BOOTLOADER")
        # A robot in its bootloader that hears any other message returns to its old program.
        assert ohc(lab, "send", "0102", "--type", "3") == 0 and all_in(lab, "IDLE")
        assert ohc(lab, "send", "0102", "--type", "3") == 0
        assert all(robot.last_message == (3, b"\x01\x02" + bytes(7)) for robot in lab.robots)

        assert ohc(lab, "calib", "uid", "77") == 0 and all_in(lab, "MOVING")
        assert ohc(lab, "calib", "left", "70") == 0
        assert ohc(lab, "calib", "right", "66") == 0
        assert ohc(lab, "calib", "straight", "61", "63") == 0
        assert all(robot.motion == "STRAIGHT" for robot in lab.robots)
        assert ohc(lab, "calib", "save") == 0 and all_in(lab, "IDLE")
        saved = {
            "uid": 77,
            "turn_left": 70,
            "turn_right": 66,
            "straight_left": 61,
            "straight_right": 63,
        }
        assert all(robot.saved_calibration == saved for robot in lab.robots)

        led = lab.status()["ohc"]["led"]
        assert ohc(lab, "led") == 0
        assert lab.wait_until(lambda lab: lab.status()["ohc"]["led"] != led, 1.0)

        assert ohc(lab, "run", "--duration", "0", "--keep") == 0
        assert lab.wait_until(lambda lab: lab.status()["ohc"]["broadcast"] is not None, 1.0)
        assert ohc(lab, "stop") == 0
        assert lab.wait_until(lambda lab: lab.status()["ohc"]["broadcast"] is None, 1.0)
    capsys.readouterr()


def test_port_vanishing_mid_upload_is_a_clear_error(tmp_path, capsys):
    hex_program(tmp_path / "big.hex", pages=40)
    with VirtualOHC(robots=6, ir_loss=0.0, seed=6) as lab:
        closer = threading.Timer(0.9, lab.close)
        closer.start()
        status = main(
            ["ohc", "upload", str(tmp_path / "big.hex"), "--port", lab.port, "--bootload-s", "0.3"]
        )
        closer.join()
        states = set(lab.states())
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert status == 2
    assert err.startswith("kilostation ohc upload: error: lost the OHC port")
    assert "0 complete passes" in err and "still in their bootloader" in err
    assert states == {"BOOTLOADER"}


def test_console_scripts_ohc_against_kilostation_virtual_lab():
    """Two processes, as a user runs them: `kilostation virtual-lab`, then `kilostation ohc run`."""
    script = str(Path(sys.executable).parent / "kilostation")
    lab = subprocess.Popen(
        [script, "virtual-lab", "--robots", "4", "--ir-loss", "0", "--refresh", "0.2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        ready, _, _ = select.select([lab.stdout], [], [], 60.0)
        assert ready, "kilostation virtual-lab printed nothing"
        port = lab.stdout.readline().split()[-1]
        done = subprocess.run(
            [script, "ohc", "run", "--port", port, "--duration", "0.3"],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert done.returncode == 0, done.stderr
        assert f"sent RUN on {port} for 0.3 s, then STOP" in done.stdout
        time.sleep(0.5)
        lab.send_signal(signal.SIGINT)
        out, _ = lab.communicate(timeout=20)
    finally:
        if lab.poll() is None:
            lab.kill()
    last = out.strip().splitlines()[-1]
    assert last.startswith("stopped; last status: RUNNING 4 | programs: none 4 | ")
    assert " | ohc: quiet" in last


def read_until(stream, pattern: bytes, timeout_s: float = 30.0) -> bytes:
    """Read a process's pipe until ``pattern`` appears (or it closes, or time is up)."""
    seen = b""
    deadline = time.monotonic() + timeout_s
    while pattern not in seen and time.monotonic() < deadline:
        ready, _, _ = select.select([stream], [], [], 0.2)
        if ready:
            chunk = stream.read1(4096)
            if not chunk:
                break
            seen += chunk
    return seen


def test_two_ctrl_c_during_boot_still_end_with_stop_on_the_wire(tmp_path):
    """The second Ctrl-C lands while STOP waits for its pacing gap (3 s after BOOT): it stops
    the upload at once, and the link still sends STOP on the way out. Exit 130."""
    hex_program(tmp_path / "prog.hex", pages=4)
    script = str(Path(sys.executable).parent / "kilostation")
    with VirtualOHC(robots=4, ir_loss=0.0, seed=8) as lab:
        process = subprocess.Popen(
            [
                script,
                "ohc",
                "upload",
                str(tmp_path / "prog.hex"),
                "--port",
                lab.port,
                "--bootload-s",
                "20",
                "--gap-ms",
                "3000",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        try:
            assert lab.wait_until(lambda lab: lab.status()["ohc"]["broadcast"] == "BOOT", 30.0)
            process.send_signal(signal.SIGINT)
            err = read_until(process.stderr, b"Ctrl-C again")
            assert b"interrupt: ending the upload with STOP" in err, err
            assert lab.status()["ohc"]["broadcast"] == "BOOT"  # STOP still waits for its gap
            process.send_signal(signal.SIGINT)
            out, rest = process.communicate(timeout=30)
        finally:
            if process.poll() is None:
                process.kill()
        err = (err + rest).decode()
        assert process.returncode == 130, err
        assert "kilostation ohc upload: interrupted" in err and "Traceback" not in err, err
        assert lab.wait_until(lambda lab: lab.status()["ohc"]["broadcast"] is None, 5.0)
        assert lab.status()["ohc"]["packets"]["STOP"] == 1
        assert set(lab.states()) == {"BOOTLOADER"}


def test_a_second_station_on_the_port_is_refused_naming_the_first(capsys):
    """One `kilostation ohc run` holds the lab's pty; a second station's STOP would end its
    RUN unseen, so the second opener gets one line naming the holder (exit 2), and RUN goes on."""
    script = str(Path(sys.executable).parent / "kilostation")
    with VirtualOHC(robots=4, ir_loss=0.0, seed=9) as lab:
        first = subprocess.Popen(
            [script, "ohc", "run", "--port", lab.port, "--duration", "60"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            assert lab.wait_until(lambda lab: lab.status()["ohc"]["broadcast"] == "RUN", 30.0)
            assert main(["ohc", "stop", "--port", lab.port]) == 2
            err = capsys.readouterr().err
            assert err.count("\n") == 1 and err.startswith("kilostation ohc stop: error: "), err
            assert f"cannot open serial port {lab.port}: in use by pid {first.pid} (" in err, err
            assert f"ohc run --port {lab.port}" in err, err
            assert lab.status()["ohc"]["packets"].get("STOP", 0) == 0
            assert lab.status()["ohc"]["broadcast"] == "RUN"
            first.send_signal(signal.SIGINT)  # the first station ends its RUN with STOP
            first.communicate(timeout=30)
        finally:
            if first.poll() is None:
                first.kill()
        assert lab.wait_until(lambda lab: lab.status()["ohc"]["broadcast"] is None, 5.0)
        assert main(["ohc", "stop", "--port", lab.port]) == 0  # the port is free again

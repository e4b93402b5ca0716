"""`kilostation ohc ...` end to end through a real pty: the bytes each command puts on the wire."""

import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
import tty
from pathlib import Path

import pytest
from intelhex import IntelHex

from ohc_protocol.calib import (
    calib_save,
    calib_straight,
    calib_turn_left,
    calib_turn_right,
    calib_uid,
)
from ohc_protocol.messages import Message, MessageType, boot_size_message
from ohc_protocol.packets import BootPage, ForwardMsg, ForwardMsgSingle, LedToggle, Stop
from ohc_protocol.ports import is_ohc, serial_ports
from station.apps.cli import main
from station.apps.commands.ohc import BROADCASTS
from tests.ohc_protocol.wire import PtyWire


@pytest.fixture
def wire():
    pty = PtyWire()
    yield pty
    pty.close()


def hex_file(path: Path, data: bytes) -> Path:
    hexfile = IntelHex()
    hexfile.frombytes(data, offset=0)
    hexfile.write_hex_file(str(path))
    return path


def one_line_error(stderr: str, *fragments: str) -> None:
    assert stderr.endswith("\n") and stderr.count("\n") == 1, stderr
    assert stderr.startswith("kilostation ohc")
    for fragment in fragments:
        assert fragment in stderr, stderr


@pytest.mark.parametrize("command", sorted(BROADCASTS))
def test_broadcast_commands_repeat_then_stop(wire, command, capsys):
    status = main(["ohc", command, "--port", wire.port, "--duration", "0.05"])
    message_type = MessageType[BROADCASTS[command][0]]
    assert status == 0
    assert wire.packets() == [ForwardMsg(Message.command(message_type)), Stop()]
    assert (
        f"sent {message_type.name} on {wire.port} for 0.05 s, then STOP" in capsys.readouterr().out
    )


def test_wakeup_lasts_longer_than_the_sleep_interval():
    assert BROADCASTS["wakeup"][1] > 8.0 and BROADCASTS["pause"][0] == "WAKEUP"


def test_keep_leaves_the_broadcast_running(wire, capsys):
    assert main(["ohc", "run", "--port", wire.port, "--duration", "0", "--keep"]) == 0
    assert wire.packets() == [ForwardMsg(Message.command(MessageType.RUN))]
    assert "kilostation ohc stop" in capsys.readouterr().out
    assert main(["ohc", "stop", "--port", wire.port]) == 0
    assert wire.packets()[-1] == Stop()


def test_ctrl_c_during_a_broadcast_sends_stop(wire, capsys):
    timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        status = main(["ohc", "sleep", "--port", wire.port, "--duration", "5"])
    finally:
        timer.cancel()
    assert status == 130
    assert wire.packets() == [ForwardMsg(Message.command(MessageType.SLEEP)), Stop()]
    assert "kilostation ohc: interrupted; sent STOP after SLEEP" in capsys.readouterr().err


def test_led_toggles(wire):
    assert main(["ohc", "led", "--port", wire.port]) == 0
    assert wire.packets() == [LedToggle()]


def test_send_user_message(wire):
    assert main(["ohc", "send", "01ff", "--type", "5", "--port", wire.port, "--duration", "0"]) == 0
    assert wire.packets() == [ForwardMsg(Message(b"\x01\xff" + bytes(7), 5)), Stop()]


def test_send_single_is_sent_once_without_stop(wire):
    assert main(["ohc", "send", "01 02 03", "--single", "--port", wire.port]) == 0
    assert wire.packets() == [ForwardMsgSingle(Message(b"\x01\x02\x03" + bytes(6), 0))]


@pytest.mark.parametrize(
    ("argv", "payload"),
    [
        (["uid", "0x1234"], calib_uid(0x1234)),
        (["left", "70"], calib_turn_left(70)),
        (["right", "65"], calib_turn_right(65)),
        (["straight", "60", "62"], calib_straight(60, 62)),
        (["save"], calib_save()),
    ],
)
def test_calib_modes(wire, argv, payload):
    assert main(["ohc", "calib", *argv, "--port", wire.port, "--duration", "0"]) == 0
    assert wire.packets() == [ForwardMsg(payload.to_message()), Stop()]


def test_calib_refuses_fast_motor_values_unless_forced(wire, capsys):
    assert main(["ohc", "calib", "left", "120", "--port", wire.port]) == 2
    one_line_error(capsys.readouterr().err, "motor value 120 is above 90", "--force")
    assert wire.packets() == []
    assert (
        main(["ohc", "calib", "left", "120", "--force", "--port", wire.port, "--duration", "0"])
        == 0
    )
    assert wire.packets() == [ForwardMsg(calib_turn_left(120).to_message()), Stop()]


def test_upload_end_to_end(wire, tmp_path, capsys):
    image = bytes(range(256))
    path = hex_file(tmp_path / "blink.hex", image)
    argv = ["ohc", "upload", str(path), "--port", wire.port, "--passes", "2", "--gap-ms", "10"]
    assert main([*argv, "--bootload-s", "0.05"]) == 0
    one_pass = [
        ForwardMsg(boot_size_message(2)),
        BootPage(0, image[:128]),
        BootPage(1, image[128:]),
    ]
    boot = ForwardMsg(Message.command(MessageType.BOOT))
    assert wire.packets() == [boot, *one_pass, *one_pass, Stop()]
    captured = capsys.readouterr()
    assert "blink.hex: 2 pages" in captured.out and "2 complete passes, 6 packets" in captured.out
    assert "below the 130 ms a real OHC needs" in captured.err


def test_upload_ctrl_c_cancels_with_stop(wire, tmp_path, capsys):
    path = hex_file(tmp_path / "p.hex", bytes(1000))
    timer = threading.Timer(0.4, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        status = main(
            ["ohc", "upload", str(path), "--port", wire.port, "--no-bootload", "--gap-ms", "50"]
        )
    finally:
        timer.cancel()
    assert status == 130
    packets = wire.packets()
    assert packets[-1] == Stop() and 3 <= len(packets) <= 12
    assert "kilostation ohc upload: interrupted; sent STOP" in capsys.readouterr().err


def test_upload_time_counts_pages_after_boot(wire, tmp_path, capsys):
    """--time shorter than the BOOT phase: the pages still go out, for --time after BOOT."""
    path = hex_file(tmp_path / "p.hex", bytes(300))
    argv = ["ohc", "upload", str(path), "--port", wire.port, "--time", "0.3", "--gap-ms", "20"]
    assert main([*argv, "--bootload-s", "0.5"]) == 0
    packets = wire.packets()
    boot = ForwardMsg(Message.command(MessageType.BOOT))
    assert packets[0] == boot and packets[-1] == Stop()
    pages = [p for p in packets if isinstance(p, BootPage)]
    assert len(pages) >= 3 and {p.page for p in pages} == {0, 1, 2}
    out = capsys.readouterr().out
    assert re.search(r"[1-9]\d* complete passes", out), out


@pytest.mark.parametrize(
    ("argv", "fragments"),
    [
        (["--time", "0.1"], ["--time 0.1 s cannot fit one pass of p.hex", "--gap-ms", "0.52 s"]),
        (["--time", "0.3", "--gap-ms", "200"], ["--time 0.3 s", "200 ms apart (--gap-ms)"]),
    ],
)
def test_upload_option_errors_name_the_option_and_send_nothing(
    wire, tmp_path, capsys, argv, fragments
):
    path = hex_file(tmp_path / "p.hex", bytes(300))  # 3 pages: 4 packets a pass
    assert main(["ohc", "upload", str(path), "--port", wire.port, *argv]) == 2
    one_line_error(capsys.readouterr().err, *fragments)
    assert wire.packets() == []


@pytest.mark.parametrize(
    ("argv", "fragments"),
    [
        (["send", "zz"], ["'zz' is not hex bytes"]),
        (["send", "00" * 10], ["at most 9 data bytes"]),
        (["send", "01", "--type", "200"], ["--type: must be a user message type in 0..127"]),
        (["run", "--duration", "-1"], ["--duration: must be a number of seconds in 0.."]),
        (["calib", "straight", "60", "300"], ["right: must be a motor value in 0..255"]),
        (["calib", "uid", "70000"], ["uid: must be a robot uid in 0..65535"]),
        (["upload", "x.hex", "--passes", "0"], ["--passes: must be a number of passes in 1.."]),
        (["upload", "x.hex", "--time", "0"], ["--time: must be a number of seconds > 0"]),
        (["upload", "x.hex", "--gap-ms", "20000"], ["--gap-ms: must be a number of milliseconds"]),
        (["blink"], ["invalid choice: 'blink'"]),
    ],
)
def test_bad_values_are_one_line_usage_errors(argv, fragments, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["ohc", *argv, "--port", "loop://"])
    assert exit_info.value.code == 2
    one_line_error(capsys.readouterr().err, *fragments)


def test_bad_files_and_ports_are_one_line_errors(tmp_path, capsys):
    missing = tmp_path / "missing.hex"
    assert main(["ohc", "upload", str(missing), "--port", "loop://"]) == 2
    one_line_error(capsys.readouterr().err, "No such file or directory", "missing.hex")

    bad = hex_file(tmp_path / "bad.hex", bytes(64))
    bad.write_text(bad.read_text().replace(":10001000", ":10001001", 1))
    assert main(["ohc", "upload", str(bad), "--port", "loop://"]) == 2
    one_line_error(capsys.readouterr().err, "bad.hex", "line 2")

    big = hex_file(tmp_path / "big.hex", bytes(28161))
    assert main(["ohc", "upload", str(big), "--port", "loop://"]) == 2
    one_line_error(capsys.readouterr().err, "big.hex", "28,161 bytes", "at most 28,160")

    assert main(["ohc", "run", "--port", str(tmp_path / "ttyNONE")]) == 2
    one_line_error(capsys.readouterr().err, "cannot open serial port", "ttyNONE")


def test_a_port_url_that_writes_files_is_one_line_and_leaves_the_file(wire, tmp_path, capsys):
    kept = tmp_path / "roster.toml"
    kept.write_text("[robots]\n")
    assert main(["ohc", "run", "--port", f"spy://{wire.port}?file={kept}"]) == 2
    one_line_error(
        capsys.readouterr().err, "spy:// is not allowed", "loop://, socket://, rfc2217://"
    )
    assert kept.read_text() == "[robots]\n" and wire.packets() == []


@pytest.mark.skipif(any(is_ohc(p) for p in serial_ports()), reason="an FTDI OHC is attached")
def test_no_port_and_no_ohc_lists_the_ports(capsys):
    assert main(["ohc", "run"]) == 2
    one_line_error(capsys.readouterr().err, "no OHC found", "serial ports present", "--port")


def test_ports_lists_serial_ports(capsys):
    assert main(["ohc", "ports"]) == 0
    out = capsys.readouterr().out
    assert out.strip()
    for port in serial_ports():
        assert port.device in out


def test_debug_prints_timestamped_lines(capsys):
    master, slave = os.openpty()
    tty.setraw(slave)

    def robot_prints():
        time.sleep(0.15)
        os.write(master, b"hello 1\r\nval=42\n")

    writer = threading.Thread(target=robot_prints)
    writer.start()
    try:
        assert main(["ohc", "debug", "--port", os.ttyname(slave), "--time", "0.5"]) == 0
    finally:
        writer.join()
        os.close(master)
        os.close(slave)
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(None, 1)[1] for line in lines] == ["hello 1", "val=42"]
    assert all(0.1 <= float(line.split()[0]) <= 0.5 for line in lines)


def test_console_script_runs_in_a_subprocess(wire, tmp_path):
    script = shutil.which("kilostation", path=str(Path(sys.executable).parent))
    assert script, "the kilostation console script is not installed next to this Python"
    done = subprocess.run(
        [script, "ohc", "stop", "--port", wire.port], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr
    assert wire.packets() == [Stop()]
    done = subprocess.run(
        [script, "ohc", "upload", str(tmp_path / "none.hex"), "--port", "loop://"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    one_line_error(done.stderr, "none.hex")


def test_a_device_that_replies_gets_the_old_firmware_warning(wire, capsys):
    wire.reply = b"?"
    assert main(["ohc", "run", "--port", wire.port, "--duration", "0.2"]) == 0
    err = capsys.readouterr().err
    # One byte answers RUN; the answer to STOP may or may not be in by the time of the check.
    assert re.search(r"received [12] bytes from", err) and "pre-2013 firmware" in err

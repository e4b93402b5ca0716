"""`kilostation virtual-lab`: serves a pty that robots answer on, and stops cleanly on Ctrl-C."""

import json
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sim_backend.virtual_lab.labfile import LabFileError, load_lab_file
from station.apps.cli import main
from tests.sim_backend.virtual_lab.wire import command, open_port, packet
from tests.station.cli_walk import run_cli

KILOSTATION = Path(sys.executable).parent / "kilostation"


def read_line(process, timeout_s=60.0):
    """The next stdout line of ``process`` (fails the test after ``timeout_s``: the lab prints
    its port once its programs' kernels are loaded, seconds on a busy machine)."""
    ready, _, _ = select.select([process.stdout], [], [], timeout_s)
    assert ready, "no output from kilostation virtual-lab"
    return process.stdout.readline().rstrip("\n")


def test_sigterm_stops_it_cleanly_too():
    process = subprocess.Popen(
        [sys.executable, "-m", "station.apps.cli", "virtual-lab", "--robots", "2", "--no-camera"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert read_line(process).startswith("virtual OHC with 2 robots on /dev/")
        process.terminate()
        out, err = process.communicate(timeout=10)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, err
    assert (
        out.strip().splitlines()[-1]
        == "stopped; last status: IDLE 2 | programs: none 2 | ohc: quiet, 0 packets, 0 bytes lost"
    )


def test_console_script_serves_a_pty_and_stops_on_sigint():
    process = subprocess.Popen(
        [str(KILOSTATION), "virtual-lab", "--robots", "5", "--ir-loss", "0", "--refresh", "0.2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        first = read_line(process)
        assert first.startswith("virtual OHC with 5 robots on ")
        path = first.rsplit(" ", 1)[1]
        with open_port(path) as port:
            port.write(command(0x88))  # RUN
            for _ in range(50):
                line = read_line(process)
                if "RUNNING 5" in line:
                    break
            else:
                pytest.fail("robots never shown RUNNING")
            assert "repeating RUN" in line
            port.write(packet(0))  # STOP
            time.sleep(0.3)
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=10)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, err
    last = out.strip().splitlines()[-1]
    assert last.startswith("stopped; last status: RUNNING 5 | programs: none 5 | camera: ")
    assert "frames dropped | ohc: quiet" in last
    assert err.strip() == "interrupt: stopping the virtual lab (Ctrl-C again to stop at once)"


def test_describe_writes_the_lab_file_then_serves(tmp_path):
    lab_json = tmp_path / "lab.json"
    process = subprocess.Popen(
        [str(KILOSTATION), "virtual-lab", "--robots", "3", "--no-camera", "--time-scale", "20"]
        + ["--describe", str(lab_json), "--refresh", "0.2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        port = read_line(process).rsplit(" ", 1)[1]
        assert read_line(process) == "camera: off; time scale 20"
        assert read_line(process) == f"wrote lab file {lab_json}"
        lab = load_lab_file(lab_json)
        assert lab.port == port and lab.time_scale == 20.0 and lab.camera is None
        assert [(r.tag, r.uid) for r in lab.roster] == [(1, 1), (2, 2), (3, 3)]
        assert set(json.loads(lab_json.read_text())) == {
            "port", "camera", "time_scale", "camera_height_mm", "arena", "roster",
            "robot_tag_size_mm", "robot_tag_height_mm", "robot_led_position_mm", "listener",
            "hardware",
        }  # fmt: skip
        assert lab.listener is None and lab.hardware is False
        assert lab.arena.corner_tags.ids == (583, 584, 585, 586)
        with open_port(port) as serial_port:  # the lab it describes is serving
            serial_port.write(command(0x88))  # RUN
            for _ in range(50):
                if "RUNNING 3" in read_line(process):
                    break
            else:
                pytest.fail("robots never shown RUNNING")
            serial_port.write(packet(0))
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=10)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, err


def test_a_bad_lab_file_is_one_error_naming_the_key(tmp_path):
    path = tmp_path / "lab.json"
    path.write_text(json.dumps({"port": "/dev/x", "camera": None, "time_scal": 2}))
    with pytest.raises(LabFileError) as caught:
        load_lab_file(path)
    message = str(caught.value)
    assert message.startswith(f"lab file {path}: ")
    assert "time_scal: Extra inputs are not permitted" in message
    assert "arena: Field required" in message


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--ir-loss", "1.5"], "argument --ir-loss: must be a number in 0..1, got '1.5'"),
        (["--robots", "0"], "argument --robots: must be an integer in 1..1000, got '0'"),
        (["--refresh", "0"], "argument --refresh: must be a number of seconds > 0"),
        (
            ["--time-scale", "0"],
            "argument --time-scale: must be a number of lab seconds per wall second > 0 and"
            " <= 1000, got '0'",
        ),
        (
            ["--camera-fps", "100"],
            "argument --camera-fps: must be a number of frames per lab second > 0 and <= 31",
        ),
        (["--programs", "nowhere.toml"], "programs: no such file or directory: nowhere.toml"),
    ],
)
def test_bad_values_are_one_line_errors(argv, expected, capsys):
    assert run_cli(["virtual-lab", "--no-camera", *argv]) == 2
    captured = capsys.readouterr()
    err = captured.err
    assert err.startswith("kilostation virtual-lab: error: ") and expected in err
    assert len(err.strip().splitlines()) == 1
    assert captured.out == ""  # refused before the lab opened its port


def test_bad_option_type_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as caught:
        main(["virtual-lab", "--robots", "many"])
    assert caught.value.code == 2
    assert "argument --robots: must be an integer in 1..1000, got 'many'" in capsys.readouterr().err

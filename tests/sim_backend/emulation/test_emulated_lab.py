"""An emulated virtual lab: images uploaded through the lab's pty are written byte-exact and
run on the robots' emulated ATmega328Ps, known to the registry or not."""

from __future__ import annotations

import contextlib
import select
import signal
import subprocess
import sys

from ohc_protocol.clock import LabClock
from ohc_protocol.link import OHCLink
from ohc_protocol.messages import Message, MessageType
from ohc_protocol.program import Program
from ohc_protocol.upload import UploadConfig, upload
from sim_backend.virtual_lab.lab import LiveLabConfig, VirtualLab

from .helpers import build, needs_emulation

pytestmark = needs_emulation

SCALE = 2.0  # the emulation keeps up with 2 robots at this scale on a loaded machine
UPLOAD = UploadConfig(passes=4, packet_gap_s=0.3, bootload_s=0.5)
GPIOR0, GPIOR1 = 0x3E, 0x4A


@contextlib.contextmanager
def emulated_lab(robots: int = 2):
    config = LiveLabConfig(robots=robots, time_scale=SCALE, camera=False, emulate=True)
    with VirtualLab(config) as lab, OHCLink(lab.port, clock=LabClock(SCALE)) as link:
        yield lab, link


def upload_and_run(lab: VirtualLab, link: OHCLink, image: bytes, name: str) -> None:
    upload(link, Program(name, image), UPLOAD)
    assert lab.wait_until(lambda ohc: set(ohc.states()) == {"IDLE"}, 10.0)
    link.broadcast(Message.command(MessageType.RUN), 0.5)
    assert lab.wait_until(lambda ohc: set(ohc.states()) == {"RUNNING"}, 10.0)
    lab.clock.sleep(0.5)


def test_an_upload_through_the_pty_is_written_byte_exact_and_the_new_image_runs(tmp_path):
    red, green = build(tmp_path, "busy"), build(tmp_path, "busy", GREEN=1)
    assert red != green
    with emulated_lab() as (lab, link):
        upload_and_run(lab, link, red, "red")
        assert [robot.led for robot in lab.robots] == [(3, 0, 0)] * 2
        link.broadcast(Message.command(MessageType.RESET), 0.5)  # as a station does
        upload_and_run(lab, link, green, "green")
        with lab.lock:
            boards = lab.live.emulated.boards
            flashes = [boards.flash(row) for row in range(2)]
            counting = [boards.register(row, GPIOR1) for row in range(2)]
        written = [robot.flash for robot in lab.robots]  # what the bootloader wrote, 0..0x7000
        assert all(flash.startswith(green) for flash in written)
        assert [flash[: len(written[0])] for flash in flashes] == written  # byte-exact
        assert all(set(flash[0x7000:]) == {0xFF} for flash in flashes)  # no bootloader image
        assert [robot.led for robot in lab.robots] == [(0, 3, 0)] * 2
        assert all(count > 0 for count in counting)  # the busy loop ran
        status = lab.status()
        assert status["unknown_images"] == []  # an image the registry never saw runs
        emulation = status["emulation"]
        assert emulation["robots"] == 2 and emulation["running"] == 2
        assert emulation["emulated_lab_s"] > 0.3 and emulation["lab_s_per_wall_s"] > 0


def read_line(process, timeout_s: float = 60.0) -> str:
    ready, _, _ = select.select([process.stdout], [], [], timeout_s)
    assert ready, "no output from kilostation virtual-lab --emulate"
    return process.stdout.readline().rstrip("\n")


def test_virtual_lab_emulate_reports_the_emulation_speed_on_its_status_line():
    process = subprocess.Popen(
        [sys.executable, "-m", "station.apps.cli", "virtual-lab", "--emulate", "--robots", "2"]
        + ["--no-camera", "--refresh", "0.2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        first = read_line(process)
        assert first.startswith("virtual OHC with 2 robots (emulated ATmega328P) on /dev/")
        for _ in range(10):
            line = read_line(process)
            if "emulation:" in line:
                break
        assert "emulation: " in line and "0/2 robots running" in line, line
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=10)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, err
    assert "emulated s per wall s" in out.strip().splitlines()[-1]

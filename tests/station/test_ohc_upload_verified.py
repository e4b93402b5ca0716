"""`kilostation ohc upload` with a lab file: by a program's name, watched by the lab's camera."""

from __future__ import annotations

import numpy as np

from sim_backend.virtual_lab.lab import LiveLabConfig, VirtualLab
from station.apps.cli import main


def test_ohc_upload_by_name_with_a_lab_file_names_the_robot_left_unprogrammed(tmp_path, capsys):
    config = LiveLabConfig(robots=4, time_scale=10, ir_loss=0.05, seed=5)
    with VirtualLab(config) as lab:
        lab_file = lab.write_description(tmp_path / "lab.json")
        firmware = lab._ohc._firmware  # a hidden truth: robot 0 cannot hear the OHC
        firmware.ir_loss = np.where(np.arange(4) == 0, 1.0, 0.05)
        deaf = int(lab.robots[0].uid)
        status = main(["ohc", "upload", "cs-cpvm", "--lab", str(lab_file), "--bootload-s", "1"])
        out, err = capsys.readouterr()
        programs = lab.status()["program_of"]
    assert status == 3, (out, err)
    others = sorted(set(programs) - {deaf} - {str(deaf)})
    for uid in others:
        assert f"robot {uid}: programmed" in out
        assert programs[uid] == "cs-cpvm"
    assert f"robot {deaf}: NOT programmed" in out
    assert f"1 robots not programmed: {deaf}" in err


def test_ohc_upload_refuses_an_unknown_program_name_in_one_line(capsys):
    assert main(["ohc", "upload", "no-such-program", "--port", "loop://"]) == 2
    err = capsys.readouterr().err
    assert "unknown program 'no-such-program'" in err and "Traceback" not in err


def test_ohc_upload_with_a_camera_given_explicitly_verifies_and_reports_the_loss(tmp_path, capsys):
    """--port, --camera and --roster instead of a lab file (the real backend: a real image,
    here 200 bytes of a user's build): the same verification, each robot's reason, and the
    part loss measured in the first pass."""
    from intelhex import IntelHex

    from station.backend.real import VirtualBackend, lab_connection

    image = IntelHex()
    image.frombytes(bytes(range(200)), offset=0)
    image.write_hex_file(str(tmp_path / "mine.hex"))

    config = LiveLabConfig(robots=3, time_scale=1, ir_loss=0.0, seed=3)  # as hardware
    with VirtualLab(config) as lab:
        connection = lab_connection(lab.lab_file())
        roster = connection["roster"].save(tmp_path / "roster.json")
        with VirtualBackend(lab.lab_file()) as swarm:  # the arena, calibrated once
            calibration = swarm.calibration.save(tmp_path / "arena.json")
        firmware = lab._ohc._firmware  # a hidden truth: robot 0 cannot hear the OHC
        firmware.ir_loss = np.where(np.arange(3) == 0, 1.0, 0.0)
        deaf = int(lab.robots[0].uid)
        argv = ["ohc", "upload", str(tmp_path / "mine.hex"), "--port", lab.port]
        argv += ["--camera", lab.camera_url]
        argv += ["--roster", str(roster), "--calibration", str(calibration)]
        status = main([*argv, "--bootload-s", "1"])
        out, err = capsys.readouterr()
        with lab.lock:
            pages = {int(r.uid): r.program_pages for r in lab.robots}
    assert status == 3, (out, err)
    assert f"robot {deaf}: NOT programmed (never seen in its bootloader" in out
    assert "out of the OHC's reach?" in out
    assert "part loss measured from" in out and "(--ir-loss 0.05 as the prior)" in out
    for uid, written in pages.items():  # a robot said programmed wrote both pages
        assert f"robot {uid}: programmed (seen taking pages" not in out or written == 2


def test_ohc_upload_refuses_a_roster_without_a_camera_in_one_line(capsys):
    assert main(["ohc", "upload", "s-cpvm", "--port", "loop://", "--roster", "r.json"]) == 2
    err = capsys.readouterr().err
    assert "--roster is for watching the upload: give --camera too" in err
    assert "Traceback" not in err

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

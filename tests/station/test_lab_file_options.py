"""The lab file and the options read from it: the listener's debug port, the backend --lab
implies, and the figures the README and the commands must say alike."""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from sim_backend.virtual_lab.lab import LiveLabConfig, VirtualLab
from sim_backend.virtual_lab.labfile import load_lab_file
from station.apps import options
from station.apps.cli import build_parser
from station.procedures.calibration.motor_plan import CALIBRATED_DRIFT_DEG_10CM, CALIBRATED_SHARE
from tests.station.apps.test_options_property import REQUIRED
from tests.station.cli_walk import leaf_parsers, run_cli

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text()
KILOSTATION = [sys.executable, "-m", "station.apps.cli"]


@pytest.fixture(scope="module")
def lab_json(tmp_path_factory) -> dict:
    """A lab file's contents as `virtual-lab` writes it (2 robots, no camera, no listener)."""
    lab = VirtualLab(LiveLabConfig(robots=2, camera=False))
    try:
        return lab.describe()
    finally:
        lab.close()


def write_lab(path: Path, contents: dict, **keys) -> Path:
    path.write_text(json.dumps({**contents, **keys}))
    return path


# ----- the listener's debug port -------------------------------------------------------
def test_virtual_lab_records_its_listener_and_ohc_debug_reads_its_port(tmp_path):
    lab_file = tmp_path / "lab.json"
    command = [*KILOSTATION, "virtual-lab", "--robots", "2", "--no-camera", "--listener", "2"]
    server = subprocess.Popen(
        [*command, "--describe", str(lab_file)], stdout=subprocess.PIPE, text=True, cwd=ROOT
    )
    try:
        printed = ""
        deadline = time.monotonic() + 60
        while "press Ctrl-C" not in printed and time.monotonic() < deadline:
            printed += server.stdout.readline()
        listener = load_lab_file(lab_file).listener
        assert listener is not None and listener.uid == 2
        assert f"debug serial of robot 2 on {listener.debug_port}" in printed
        assert Path(listener.debug_port).exists()
        assert run_cli(["ohc", "debug", "--lab", str(lab_file), "--time", "0.3"]) == 0
    finally:
        server.terminate()
        server.communicate(timeout=30)


def test_ohc_debug_prints_what_the_lab_files_listener_prints(tmp_path, capsys):
    lab = VirtualLab(LiveLabConfig(robots=2, camera=False))
    try:
        port = lab.wire_listener(1)
        lab_file = lab.write_description(tmp_path / "lab.json")
        assert json.loads(lab_file.read_text())["listener"] == {"uid": 1, "debug_port": port}
        printing = threading.Timer(0.5, lab._debug.write_line, ["heard 2 at 41 mm"])
        printing.start()  # once the reader is open, as a robot prints while it is read
        assert run_cli(["ohc", "debug", "--lab", str(lab_file), "--time", "2"]) == 0
    finally:
        printing.cancel()
        lab.close()
    assert "heard 2 at 41 mm" in capsys.readouterr().out


def test_a_lab_file_without_a_listener_is_one_line_for_the_debug_commands(
    lab_json, tmp_path, capsys
):
    lab_file = write_lab(tmp_path / "lab.json", lab_json)
    assert run_cli(["ohc", "debug", "--lab", str(lab_file), "--time", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "records no listener's debug port" in err[0]
    (tmp_path / "cal").mkdir()
    (tmp_path / "cal" / "roster.toml").write_text("[[robot]]\ntag = 1\nuid = 1\n")
    argv = ["calibrate", "distance", str(tmp_path / "cal"), "--lab", str(lab_file)]
    assert run_cli(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--listener UID is needed" in err[0]


def test_calibrate_distance_refuses_a_listener_the_lab_did_not_wire(lab_json, tmp_path, capsys):
    wired = {"uid": 1, "debug_port": "/dev/pts/nonexistent"}
    lab_file = write_lab(tmp_path / "lab.json", lab_json, listener=wired)
    (tmp_path / "cal").mkdir()
    (tmp_path / "cal" / "roster.toml").write_text("[[robot]]\ntag = 1\nuid = 1\n")
    argv = ["calibrate", "distance", str(tmp_path / "cal"), "--lab", str(lab_file)]
    assert run_cli([*argv, "--listener", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the lab file's listener is robot 1" in err[0]


# ----- --lab implies --backend -----------------------------------------------------------
def backend_commands() -> list[tuple[tuple[str, ...], argparse.ArgumentParser]]:
    """Every command with both --backend and --lab."""
    found = []
    for path, parser in leaf_parsers():
        dests = {action.dest for action in parser._actions}
        if {"backend", "lab"} <= dests:
            found.append((path, parser))
    return found


def without_backend(command: tuple[str, ...]) -> list[str]:
    """The command's required arguments, less its --backend."""
    argv = list(REQUIRED.get(command, []))
    if "--backend" in argv:
        at = argv.index("--backend")
        del argv[at : at + 2]
    return [*command, *argv]


def test_every_command_with_backend_and_lab_is_found():
    assert {path for path, _ in backend_commands()} >= {
        ("trial", "run"),
        ("calibrate", "roster"),
        ("calibrate", "motors"),
        ("calibrate", "distance"),
        ("place",),
        ("panel",),
    }


@pytest.mark.parametrize("hardware, implied", [(False, "virtual"), (True, "real")])
def test_lab_implies_the_backend_on_every_command(lab_json, tmp_path, hardware, implied):
    lab_file = write_lab(tmp_path / "lab.json", lab_json, hardware=hardware)
    parser = build_parser()
    for command, _ in backend_commands():
        args = parser.parse_args([*without_backend(command), "--lab", str(lab_file)])
        options.resolve_backend(args)
        assert args.backend == implied, command


@pytest.mark.parametrize(
    "backend, hardware, message",
    [
        ("sim", False, "--lab cannot be used with the sim backend"),
        ("sim", True, "--lab cannot be used with the sim backend"),
        ("virtual", True, "--backend virtual contradicts --lab, a lab file of hardware"),
    ],
)
def test_a_backend_the_lab_file_contradicts_is_one_line(
    lab_json, tmp_path, monkeypatch, capsys, backend, hardware, message
):
    monkeypatch.chdir(tmp_path)  # the commands' other files, as REQUIRED names them
    Path("trial.toml").write_text('program = "cpvm"\nduration_s = 5\n[robots]\ncount = 2\n')
    Path("lab").mkdir()
    Path("lab/roster.toml").write_text("[[robot]]\ntag = 1\nuid = 1\n")
    lab_file = write_lab(tmp_path / "lab.json", lab_json, hardware=hardware)
    for command, _ in backend_commands():
        argv = [*without_backend(command), "--backend", backend, "--lab", str(lab_file)]
        assert run_cli(argv) == 2, command
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], (command, err)


def test_a_command_without_backend_or_lab_asks_for_one(capsys):
    assert run_cli(without_backend(("calibrate", "roster"))) == 2
    assert "choose a backend" in capsys.readouterr().err


# ----- what the README and the commands say alike ---------------------------------------
def test_the_readme_quotes_the_motor_targets_the_command_checks():
    figures = re.findall(
        r"(\d+(?:\.\d+)?)% (?:of (?:them|the targets) )?and (\d+(?:\.\d+)?) "
        r"(?:deg/10 cm|degrees? per 10 cm)",
        " ".join((README + (ROOT / "docs" / "lab-day.md").read_text()).split()),
    )
    assert figures, "the README names no motor targets"
    for share, drift in figures:
        assert (float(share), float(drift)) == (100 * CALIBRATED_SHARE, CALIBRATED_DRIFT_DEG_10CM)


def seed_defaults() -> dict[tuple[str, ...], object]:
    """Every command's --seed default (None: the model's, which the command passes on)."""
    found = {}
    for path, parser in leaf_parsers():
        for action in parser._actions:
            if "--seed" in action.option_strings:
                found[path] = action.default
    return found


def test_every_command_has_one_seed_default():
    from sim_backend.pso.config import StudyConfig as PSOConfig
    from sim_backend.study.config import StudyConfig
    from sim_backend.world.config import WorldConfig
    from station.procedures.trials.spec import TrialSpec

    defaults = seed_defaults()
    assert len(defaults) >= 6
    scenario = defaults.pop(("demo",))  # the demo's seed belongs to its scenario
    assert f"`--seed` ({scenario})" in README
    assert {default for default in defaults.values()} <= {options.DEFAULT_SEED, None}, defaults
    models = (WorldConfig, PSOConfig, StudyConfig, TrialSpec)
    assert {model.model_fields["seed"].default for model in models} == {options.DEFAULT_SEED}
    assert f"Every `--seed` defaults to {options.DEFAULT_SEED}" in README

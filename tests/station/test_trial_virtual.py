"""Trials on the virtual lab: through the CLI, against the simulator, a lab that dies, a camera
that drops frames. The lab runs many times faster than real time."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from intelhex import IntelHex

from sim_backend.controllers.pvm import STATE_NAMES
from sim_backend.programs.led_states import (
    MIN_LED_CONFIDENCE,
    PVM_FAMILY_LED_STATES,
    led_state_codes,
)
from sim_backend.virtual_lab.camera import CameraFrame
from sim_backend.virtual_lab.lab import LiveLabConfig, VirtualLab
from station.apps.cli import main
from station.backend.real import RealBackend, lab_connection
from station.procedures.recording import read_entities
from station.procedures.trials.runner import run_trial
from station.procedures.trials.spec import trial_spec_from_dict
from station.procedures.trials.trajectory import table_program_states
from tests.station.labs import roster_and_calibration
from vision_tracker.pipeline import TRAJECTORY_COLUMNS
from vision_tracker.tracker import PREDICTED, SEEN

pytestmark = pytest.mark.usefixtures("warm_kernels")

ROBOTS = 5
PVM_COLOURS = led_state_codes(PVM_FAMILY_LED_STATES)
SCALE = 10.0
SPEC = {
    "program": "cpvm",
    "duration_s": 12.0,
    "sample_hz": 2.0,
    "seed": 5,
    "robots": {"count": ROBOTS},
}


def glitching(frames, every: int = 4):
    """The camera's frames with every ``every``-th one blank (a glitch) and the one after dropped."""
    for k, frame in enumerate(frames):
        if k % every == every - 1:
            yield CameraFrame(np.full_like(frame.image, 128), frame.t_s, frame.index)
        elif k % every != 0 or k == 0:
            yield frame


def test_frames_blank_or_dropped_by_the_camera_are_predicted_and_still_written(tmp_path):
    spec = trial_spec_from_dict({**SPEC, "sample_hz": 10.0})
    with VirtualLab(LiveLabConfig(robots=ROBOTS, time_scale=5.0, seed=5)) as lab:
        options = lab_connection(lab.lab_file())
        options["camera"] = glitching(lab.frames())
        # real_robots=False: the lab's robots run the stand-in images a real swarm must not get
        told: list[str] = []
        with RealBackend(**options, real_robots=False, notify=told.append) as backend:
            result = run_trial(backend, spec, tmp_path / "out")
    assert not result.interrupted
    # the station says, while the trial runs, that it tracks fewer frames than the camera sent
    lag = [line for line in told if "frames the camera sent" in line]
    assert len(lag) == 1, told
    tracked, sent, _, untracked = (int(n) for n in re.findall(r"\b(\d+)\b", lag[0])[:4])
    assert tracked + untracked == sent and untracked >= sent // 5  # one frame in four dropped
    trajectory = pd.read_parquet(tmp_path / "out" / "trajectory.parquet")
    per_sample = trajectory.groupby("t_s").size()
    assert per_sample.eq(ROBOTS).all() and len(per_sample) == result.samples > 10
    predicted = trajectory[trajectory["state"] == PREDICTED]
    assert predicted["t_s"].nunique() >= 3
    assert np.isfinite(predicted[["x_mm", "y_mm"]].to_numpy()).all()
    assert (trajectory["state"] == SEEN).mean() > 0.5
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["state_names"] == ["unseen", "seen", "predicted", "lost"]


def write_spec(tmp_path, **changes) -> Path:
    """The spec as a TOML file (a few flat keys and the robots table)."""
    spec = {**SPEC, **changes}
    lines = [f'program = "{spec["program"]}"']
    lines += [f"{key} = {spec[key]}" for key in ("duration_s", "sample_hz", "seed")]
    lines += ["[robots]", f"count = {spec['robots']['count']}"]
    if "motion_preset" in spec:
        lines += ["[sim]", f'motion_preset = "{spec["motion_preset"]}"']
    path = tmp_path / "trial.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_trial_on_the_virtual_backend_through_the_cli(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["trial", "run", str(write_spec(tmp_path)), "--backend", "virtual", "--out", str(out)]
    assert main([*argv, "--time-scale", str(SCALE)]) == 0
    assert f"trial run: cpvm, {ROBOTS} robots on virtual, " in capsys.readouterr().out
    table = pq.read_table(out / "trajectory.parquet")
    trajectory = table.to_pandas()
    columns = [*TRAJECTORY_COLUMNS, "led", "led_confidence", "program_state"]
    assert list(trajectory.columns) == columns
    assert sorted(trajectory["uid"].unique()) == list(range(1, ROBOTS + 1))
    # CPVM's states as the camera read them from the LEDs, named as the simulator names them
    assert table_program_states(table) == STATE_NAMES
    read = trajectory[trajectory["program_state"] >= 0]
    assert len(read) > 0.5 * len(trajectory) and set(read["program_state"]) <= {0, 1, 2, 3, 4}
    colours = {code: STATE_NAMES.index(name) for code, name in PVM_COLOURS.items()}
    assert (read["led"].map(colours) == read["program_state"]).all()
    assert (read["led_confidence"] >= MIN_LED_CONFIDENCE).all()
    unsure = trajectory[trajectory["led_confidence"].fillna(0) < MIN_LED_CONFIDENCE]
    assert (unsure["program_state"] == -1).all()
    times = trajectory["t_s"].unique()
    assert times.min() >= 1.0 - 1e-6 and times.max() <= 12.0 + 1e-6 and len(times) > 5
    assert (np.diff(times) > 0).all()
    summary = json.loads((out / "summary.json").read_text())
    upload = summary["upload"]  # passes until the camera sees no robot in the bootloader
    assert summary["backend"] == "virtual" and upload["passes_completed"] >= 1
    assert upload["verified"] and set(upload["programmed"]) == {
        str(u) for u in range(1, ROBOTS + 1)
    }
    assert 10.9 < summary["observed_s"] <= 12.0  # the last sample on the disk (about 11 s)
    assert (
        summary["upload"]["controller"].startswith("cpvm") and "declared_successes" not in summary
    )
    assert max(summary["moved_mm"].values()) > 5.0
    entities = read_entities(out / "trial.rrd", content="/real/**")
    assert {"/real/arena", "/real/arena/field", "/real/arena/robots", "/real/arena/trails"} <= set(
        entities
    )
    assert entities["/real/arena/robots"].num_rows == summary["samples"]


def built_cpvm(folder: Path) -> Path:
    """A program file for CPVM with an image of its own, as `programs build` would give (the
    built-in programs have stand-in images in the tests, which the real backend refuses)."""
    hexfile = IntelHex()
    hexfile.frombytes(bytes((7 * i + 3) % 256 for i in range(300)), offset=0)
    hexfile.write_hex_file(str(folder / "cpvm-built.hex"))
    path = folder / "cpvm-built.toml"
    path.write_text(
        'name = "cpvm-built"\nhex = "cpvm-built.hex"\n'
        'controller = "sim_backend.controllers.pvm:pvm_controller"\n'
        '[options]\nalgorithm = "cpvm"\n'
    )
    return path


def real_trial_argv(lab, tmp_path, spec: Path) -> list[str]:
    """`trial run SPEC --backend real` on the lab's port and camera, as a user types it."""
    roster, calibration = roster_and_calibration(lab, tmp_path)
    argv = ["trial", "run", str(spec), "--backend", "real"]
    argv += ["--port", lab.port, "--camera", lab.camera_url, "--roster", str(roster)]
    return [*argv, "--calibration", str(calibration), "--time-scale", str(SCALE)]


def test_a_trial_on_the_real_backend_pointed_at_a_lab_s_port_and_camera(tmp_path, capsys):
    program = built_cpvm(tmp_path)
    config = LiveLabConfig(robots=ROBOTS, time_scale=SCALE, seed=6, programs=(str(program),))
    with VirtualLab(config) as lab:
        out = tmp_path / "out"
        spec = write_spec(tmp_path, duration_s=10.0, program="cpvm-built")
        argv = [*real_trial_argv(lab, tmp_path, spec), "--programs", str(program)]
        assert main([*argv, "--out", str(out)]) == 0
        assert set(lab.status()["program_of"].values()) == {"cpvm-built"}
    assert "arena calibrated" not in capsys.readouterr().err  # it used the calibration given
    summary = json.loads((out / "summary.json").read_text())
    assert summary["backend"] == "real" and summary["uids"] == list(range(1, ROBOTS + 1))
    assert summary["samples"] >= 3 and summary["interrupted"] is False
    assert set(read_entities(out / "trial.rrd", content="/real/**")) >= {"/real/arena/robots"}


def test_the_real_backend_refuses_a_stand_in_image_naming_programs_build(tmp_path, capsys):
    """A stand-in halts real robots: `--backend real` refuses it before the upload starts."""
    with VirtualLab(LiveLabConfig(robots=ROBOTS, time_scale=SCALE, seed=6)) as lab:
        argv = real_trial_argv(lab, tmp_path, write_spec(tmp_path, duration_s=10.0))
        assert main([*argv, "--out", str(tmp_path / "out")]) == 2
        # No BOOT (the robots would be in their bootloader) and no page; the safe stop ran.
        assert "BOOTPAGE" not in lab.status()["ohc"]["packets"]
        assert set(lab.status()["states"]) == {"IDLE"}
    safe_stop, error = capsys.readouterr().err.splitlines()  # the safe stop, said; the error
    assert safe_stop.startswith("kilostation: safe stop (error: program 'cpvm' has only a stand-in")
    assert error.startswith("kilostation trial run: error: program 'cpvm' has only a stand-in ")
    assert "which halts real robots" in error and "`kilostation programs build" in error


def test_the_same_spec_on_sim_and_virtual_starts_the_same_robots_in_the_same_places(tmp_path):
    spec = write_spec(tmp_path, motion_preset="kilobot", duration_s=20.0)
    runs = {}
    for backend in ("sim", "virtual"):
        out = tmp_path / backend
        argv = ["trial", "run", str(spec), "--backend", backend, "--out", str(out)]
        assert main(argv + (["--time-scale", str(SCALE)] if backend == "virtual" else [])) == 0
        runs[backend] = pd.read_parquet(out / "trajectory.parquet")
    sim, virtual = runs["sim"], runs["virtual"]
    assert set(sim["uid"]) == set(virtual["uid"]) == set(range(1, ROBOTS + 1))

    def first(table):
        return table[table["t_s"] == table["t_s"].min()].set_index("uid")[["x_mm", "y_mm"]]

    apart = np.hypot(*(first(sim) - first(virtual).loc[first(sim).index]).to_numpy().T)
    assert np.median(apart) < 15.0  # the same seed places them alike; 1 lab s of running since

    def speed(table):  # mm per lab s along each robot's path, median over robots
        table = table.sort_values(["uid", "t_s"])
        steps = (
            table.groupby("uid")[["x_mm", "y_mm"]].diff().pipe(lambda d: np.hypot(d.x_mm, d.y_mm))
        )
        span = table.groupby("uid")["t_s"].agg(lambda t: t.max() - t.min())
        return float((steps.groupby(table["uid"]).sum() / span).median())

    assert 0.4 < speed(virtual) / speed(sim) < 2.5


@pytest.mark.slow
def test_a_lab_killed_mid_trial_is_a_clear_error_and_keeps_the_data(tmp_path):
    lab_json = tmp_path / "lab.json"
    lab = subprocess.Popen(
        [str(KILOSTATION), "virtual-lab", "--robots", str(ROBOTS), "--time-scale", "5",
         "--seed", "3", "--describe", str(lab_json), "--refresh", "5"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )  # fmt: skip
    out = tmp_path / "out"
    spec = write_spec(tmp_path, duration_s=600.0)
    # no upload: its passes wait on the camera (5 frames a second here), and this test is
    # about the observation the lab's death cuts short
    spec.write_text("upload = false\n" + spec.read_text())
    trial = None
    try:
        wait_for(lab_json)
        trial = subprocess.Popen(
            [str(KILOSTATION), "trial", "run", str(spec),
             "--backend", "virtual", "--lab", str(lab_json), "--out", str(out)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )  # fmt: skip
        wait_for(out / "trajectory.segments")  # the first lab second is on the disk
        time.sleep(1.0)  # a few more lab seconds of the trial
        lab.kill()
        _, err = trial.communicate(timeout=60)
    finally:
        for process in (lab, trial):
            if process is not None and process.poll() is None:
                process.kill()
    assert trial.returncode == 2, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("kilostation trial run: error: ") and "stream" in last
    assert "the trial stopped during the observation, kept" in last
    assert "safe stop failed" in err  # the port went with the lab
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and "stream" in summary["error"]
    trajectory = pd.read_parquet(out / "trajectory.parquet")
    assert trajectory["t_s"].nunique() == summary["samples"] > 2


KILOSTATION = Path(sys.executable).with_name("kilostation")


def wait_for(path: Path, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not path.exists():
        if time.monotonic() > deadline:
            pytest.fail(f"{path} never appeared")
        time.sleep(0.1)


def test_a_trial_on_the_real_backend_reaching_a_lab_through_its_lab_file(tmp_path, capsys):
    program = built_cpvm(tmp_path)
    config = LiveLabConfig(robots=ROBOTS, time_scale=5.0, seed=7, programs=(str(program),))
    with VirtualLab(config) as lab:
        lab_file = lab.write_description(tmp_path / "lab.json")
        out = tmp_path / "out"
        spec = write_spec(tmp_path, duration_s=4.0, program="cpvm-built")
        argv = ["trial", "run", str(spec), "--backend", "real", "--programs", str(program)]
        assert main([*argv, "--lab", str(lab_file), "--out", str(out)]) == 0, capsys.readouterr()
        assert set(lab.status()["program_of"].values()) == {"cpvm-built"}  # the file's port
    summary = json.loads((out / "summary.json").read_text())  # tracked by the file's roster
    assert summary["backend"] == "real" and summary["uids"] == list(range(1, ROBOTS + 1))
    assert summary["interrupted"] is False

"""A trial's data survives a crash and a full disk; a late Ctrl-C in a match exits 130; a
safe stop that fails says why."""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pandas as pd
import pytest

from sim_backend.world.config import WorldConfig
from station.apps.cli import main
from station.backend.sim import SimBackend
from station.procedures.recording import read_entities
from station.procedures.trials.runner import TrialError, run_trial
from station.procedures.trials.spec import load_trial_spec
from station.procedures.trials.trajectory import SEGMENTS_DIR, read_trajectory

KILOSTATION = Path(sys.executable).with_name("kilostation")

SPEC = """
program = "s-cpvm"
duration_s = {duration}
sample_hz = {hz}
seed = 7

[robots]
count = {robots}

[[start]]
command = "run"
duration_s = 1.0

[[end]]
command = "pause"
duration_s = 1.0
"""


def write_spec(folder: Path, duration: float, hz: int = 5, robots: int = 8) -> Path:
    path = folder / "trial.toml"
    path.write_text(SPEC.format(duration=duration, hz=hz, robots=robots))
    return path


def read_summary(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())


def run_main(argv: list[str]) -> tuple[int, str]:
    """The CLI in this process; its exit status and what it printed."""
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        status = main(argv)
    return status, printed.getvalue()


def wait_for_samples(process: subprocess.Popen, out: Path, samples: int) -> dict:
    """The summary of a running trial once it says ``samples`` are on the disk."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and process.poll() is None:
        if (out / "summary.json").is_file() and read_summary(out)["samples"] >= samples:
            return read_summary(out)
        time.sleep(0.05)
    pytest.fail(f"the trial never got {samples} samples to the disk ({process.poll()=})")


@pytest.mark.slow
def test_a_trial_killed_mid_run_keeps_every_flushed_second_and_can_be_matched(tmp_path):
    spec = write_spec(tmp_path, 600.0)
    out = tmp_path / "out"
    process = subprocess.Popen(
        [str(KILOSTATION), "trial", "run", str(spec), "--backend", "sim", "--out", str(out),
         "--time-scale", "10"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        running = wait_for_samples(process, out, 15)
        assert running["status"] == "running" and running["phase"] == "the observation"
    finally:
        process.kill()  # SIGKILL: nothing of the station runs after this
        process.wait(timeout=60)
    summary = read_summary(out)
    assert summary["status"] == "running" and summary["samples"] >= 15  # how far it got
    assert not (out / "trajectory.parquet").exists()  # never finished ...
    table = read_trajectory(out).to_pandas()  # ... but every segment reads
    assert table["t_s"].nunique() >= summary["samples"]  # (one more segment may have landed)
    assert table["t_s"].max() - summary["observed_s"] <= 1.5
    assert (table.groupby("t_s").size() == 8).all()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Rerun: a file without its footer (never closed)
        robots = read_entities(out / "trial.rrd", content="/sim/**")["/sim/arena/robots"]
    assert robots.num_rows >= summary["samples"]  # flushed with every segment

    match = tmp_path / "match"
    argv = ["trial", "match", str(spec), "--real-from", str(out), "--runs", "2"]
    status, printed = run_main([*argv, "--out", str(match)])
    assert status == 0, printed
    data = json.loads((match / "match.json").read_text())
    assert data["trial"]["real_interrupted"] is True  # a run cut off is not a finished one
    kept = pd.read_parquet(match / "real" / "trajectory.parquet")  # joined in the match
    assert len(kept) == len(table)
    assert not (match / "real" / SEGMENTS_DIR).exists()


@pytest.fixture
def small_disk(tmp_path):
    """A folder on a 200 KiB tmpfs of its own (skipped where mounting is not permitted)."""
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root")
    folder = tmp_path / "disk"
    folder.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(folder)],
        capture_output=True,
        text=True,
    )
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.strip()}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], check=False)


def test_a_full_disk_pauses_the_swarm_keeps_what_was_written_and_exits_2(
    small_disk, tmp_path, capsys
):
    out = small_disk / "out"
    spec = write_spec(tmp_path, 60.0, hz=10, robots=20)
    assert main(["trial", "run", str(spec), "--backend", "sim", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "safe stop (error: the disk is full" in "\n".join(err)  # the swarm was paused
    assert err[-1].startswith(
        f"kilostation trial run: error: the disk is full: nothing more could be written in {out}; "
        "kept "
    )
    assert "Traceback" not in "\n".join(err)
    summary = read_summary(out)
    assert summary["status"] == "failed" and summary["error"].startswith("the disk is full")
    assert summary["samples"] > 0 and summary["observed_s"] < 60.0
    table = read_trajectory(out).to_pandas()
    assert table["t_s"].nunique() == summary["samples"]  # all that the summary says is there
    assert f"kept {summary['samples']} samples" in err[-1]


@pytest.mark.slow
def test_ctrl_c_late_in_a_match_from_a_kept_run_exits_130_and_keeps_what_finished(tmp_path):
    spec = write_spec(tmp_path, 12.0)
    run = tmp_path / "run"
    assert main(["trial", "run", str(spec), "--backend", "sim", "--out", str(run)]) == 0
    match = tmp_path / "match"
    process = subprocess.Popen(
        [str(KILOSTATION), "trial", "match", str(spec), "--real-from", str(run), "--runs", "2",
         "--out", str(match)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    ensemble = match / "ensemble" / "trajectory.parquet"
    deadline = time.monotonic() + 180
    while not ensemble.exists() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert process.poll() is None, "the match ended before it could be interrupted"
    process.send_signal(signal.SIGINT)  # the simulated runs are done: later than any check
    _, err = process.communicate(timeout=180)
    assert process.returncode == 130, err
    assert "kilostation trial match: interrupted" in err
    assert pd.read_parquet(ensemble)["run"].nunique() == 2  # what finished is kept
    assert (match / "real" / "trajectory.parquet").is_file()


class _SilentLinkBackend(SimBackend):
    """A simulated swarm whose link stops answering (an empty TimeoutError) once cut."""

    cut = False

    def _stop_broadcast(self) -> None:
        if self.cut:
            raise TimeoutError
        super()._stop_broadcast()


def test_a_safe_stop_that_fails_says_why(tmp_path):
    spec = load_trial_spec(write_spec(tmp_path, 60.0))
    notes: list[str] = []
    seen: list[float] = []
    backend = _SilentLinkBackend(WorldConfig(robots=8, seed=7), notify=notes.append)

    def stop() -> bool:
        backend.cut = len(seen) >= 5
        return backend.cut

    with backend:
        result = run_trial(backend, spec, tmp_path / "out", stop=stop, progress=seen.append)
    assert result.interrupted
    assert "safe stop failed: TimeoutError" in notes  # the runner's safe stop
    notes.clear()
    cut = _SilentLinkBackend(WorldConfig(robots=8, seed=7), notify=notes.append)
    with pytest.raises(TrialError), cut:  # the backend's own, leaving its block by an error
        cut.run(1.0)
        cut.cut = True
        raise TrialError("the camera went dark")
    assert notes[-1] == "safe stop failed: TimeoutError"


def test_a_segment_torn_by_a_power_cut_is_skipped_by_the_readers(tmp_path):
    """Segments are synced at most once a wall second: one a power cut tore (written, never
    synced) is left out, and the rows of every other segment are read and joined."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from station.procedures.trials.trajectory import SEGMENTS_DIR, join_segments, read_trajectory

    segments = tmp_path / SEGMENTS_DIR
    segments.mkdir()
    for k in range(3):
        pq.write_table(
            pa.table({"t_s": [float(k)], "uid": [k]}), segments / f"part-{k:06d}.parquet"
        )
    (segments / "part-000003.parquet").write_bytes(b"PAR1\x00\x00")  # torn
    assert read_trajectory(tmp_path).column("uid").to_pylist() == [0, 1, 2]
    joined = join_segments(segments, tmp_path / "trajectory.parquet")
    assert pq.read_table(joined).column("t_s").to_pylist() == [0.0, 1.0, 2.0]
    assert not segments.exists()

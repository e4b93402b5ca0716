"""A second Ctrl-C stops a study at once, keeps its finished chunks and leaves no summary that
describes fewer runs than the parts hold."""

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

from station.apps.cli import main

KILOSTATION = str(Path(sys.executable).with_name("kilostation"))
PROMPT_S = 5.0  # from the second Ctrl-C to the exit, on a loaded machine (a chunk takes 20 s+)


class Study:
    """A study command in a subprocess whose stderr is collected as it comes."""

    def __init__(self, argv: list[str]) -> None:
        self.process = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        self.err = bytearray()
        self.reader = threading.Thread(target=self._collect, daemon=True)
        self.reader.start()

    def _collect(self) -> None:
        while chunk := self.process.stderr.read1(4096):
            self.err.extend(chunk)

    def wait_for(self, ready, timeout: float = 180) -> None:
        deadline = time.monotonic() + timeout
        while not ready():
            assert time.monotonic() < deadline and self.process.poll() is None, self.err.decode()
            time.sleep(0.05)

    def ctrl_c_twice(self) -> float:
        """Two real SIGINTs half a second apart; the seconds from the second to the exit."""
        self.process.send_signal(signal.SIGINT)
        time.sleep(0.5)
        self.process.send_signal(signal.SIGINT)
        sent = time.monotonic()
        try:
            self.process.wait(timeout=120)
        finally:
            self.process.kill()
        elapsed = time.monotonic() - sent
        self.reader.join(timeout=10)
        return elapsed


@pytest.mark.parametrize("workers", ["1", "2"])
def test_a_second_ctrl_c_stops_pso_study_at_once(tmp_path, workers):
    out = tmp_path / "study"
    study = Study(
        [KILOSTATION, "pso-study", "--out", str(out), "--functions", "rastrigin"]
        + ["--algorithms", "npso", "--iterations", "20000", "--runs", "50"]
        + ["--workers", workers]
    )
    study.wait_for(lambda: b"0/200" in study.err)
    elapsed = study.ctrl_c_twice()
    err = study.err.decode()
    assert study.process.returncode == 130, err
    assert elapsed < PROMPT_S, err
    assert "Traceback" not in err
    assert f"stopped at once: 0 of 200 runs kept in {out / 'parts'}" in err
    assert "the same command again computes the rest" in err


def test_a_second_ctrl_c_leaves_no_summary_of_fewer_runs_than_the_parts(tmp_path):
    out = tmp_path / "study"
    argv = ["swarm-study", "--out", str(out), "--algorithms", "pvm,cpvm", "--conditions"]
    argv += ["0:1,10:0.8", "--robots", "12", "--runs", "2", "--duration", "300"]
    parts = out / "parts"

    def written() -> int:
        return len(list(parts.glob("*.samples.parquet")))

    def interrupt_after_the_first_part() -> None:
        while written() < 1:
            time.sleep(0.05)
        os.kill(os.getpid(), signal.SIGINT)

    sender = threading.Thread(target=interrupt_after_the_first_part, daemon=True)
    sender.start()
    assert main(argv) == 130  # a first Ctrl-C: the summary of the chunk that finished
    sender.join(timeout=5)
    assert "**Interrupted**: 2 of 8 runs" in (out / "summary.md").read_text()
    study = Study([KILOSTATION, *argv])  # resumed, then stopped at once
    study.wait_for(lambda: written() >= 2)
    elapsed = study.ctrl_c_twice()
    err = study.err.decode()
    assert study.process.returncode == 130, err
    assert elapsed < PROMPT_S and "Traceback" not in err, err
    kept = re.search(r"stopped at once: (\d+) of 8 runs kept in (.+), no summary written", err)
    assert kept and kept.group(2) == str(parts), err
    runs = pd.concat([pd.read_parquet(p) for p in parts.glob("*.runs.parquet")])
    assert runs.groupby(["algorithm", "distance_noise", "msg_success"])["run"].nunique().sum() == (
        int(kept.group(1))
    )
    assert int(kept.group(1)) >= 4
    for name in ("summary.md", "summary.csv", "runs.parquet", "samples.parquet"):
        assert not (out / name).exists(), name  # the earlier run's, of fewer runs, is gone
    assert not (out / "figures" / "convergence_parabolic.png").exists()

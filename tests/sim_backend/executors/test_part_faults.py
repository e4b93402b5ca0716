"""Study folders survive a full disk and damaged parts: what finished is kept, the rest redone."""

import errno
import io
import json
import os
import re
import shutil

import pandas as pd
import pytest
from pandas.testing import assert_frame_equal

from sim_backend.executors.parts import PartStore
from station.apps.cli import main

SWARM = ["--algorithms", "pvm,cpvm", "--conditions", "0:1,10:0.8", "--robots", "6"]
SWARM += ["--runs", "2", "--duration", "4"]  # 4 chunks of 2 runs
PSO = ["--functions", "sphere,rastrigin", "--algorithms", "pso", "--noise", "0,0.5"]
PSO += ["--runs", "3", "--iterations", "10", "--particles", "6"]  # 4 chunks of 3 runs
SWEEP = '[study]\nalgorithm = "cpvm"\nruns = 2\nduration_s = 4\n[grid]\nrobots = [6, 7]\n'


def command(name: str, out, tmp_path) -> list[str]:
    """A small study of the named command into ``out``: 4 chunks (the sweep: 2 points of 4)."""
    if name == "swarm-study":
        return ["swarm-study", "--out", str(out), *SWARM]
    if name == "pso-study":
        return ["pso-study", "--out", str(out), *PSO]
    spec = tmp_path / "sweep.toml"
    spec.write_text(SWEEP)
    return ["sweep", str(spec), "--out", str(out)]


PROGRESS = re.compile(r"^(pso-study|swarm-study|sweep):? .*\|")  # a progress bar's line
RESULTS = {"swarm-study": "runs.parquet", "pso-study": "runs.parquet", "sweep": "sweep.parquet"}


class Disk:
    """A disk with ``free`` bytes left: a file opened on it refuses, as a full disk does, the
    write that would go past them (and every write after)."""

    def __init__(self, free: int) -> None:
        self.free = free

    def open(self, path):
        return _BudgetFile(path, self)


class _BudgetFile(io.FileIO):
    def __init__(self, path, disk: Disk) -> None:
        super().__init__(path, "wb")
        self.disk = disk

    def write(self, data) -> int:
        size = memoryview(data).nbytes
        if size > self.disk.free:
            self.disk.free = 0
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.disk.free -= size
        return super().write(data)


def part_files(out) -> list:
    """Every file in the study's part folders (parts, settings, temporary files)."""
    return sorted(path for path in out.rglob("*") if path.parent.name == "parts")


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """The folder of each command's small study run at a stretch (made on first use)."""
    made = {}

    def folder(name: str):
        if name not in made:
            made[name] = tmp_path_factory.mktemp(name)
            assert main(command(name, made[name] / "out", made[name])) == 0
        return made[name] / "out"

    return folder


@pytest.mark.parametrize("name", ["swarm-study", "pso-study", "sweep"])
def test_a_full_disk_keeps_the_finished_parts_and_is_one_line(
    name, finished, tmp_path, capsys, monkeypatch
):
    whole = finished(name)
    written = part_files(whole)
    out = tmp_path / "full"
    monkeypatch.setattr(
        PartStore, "opener", staticmethod(Disk(sum(p.stat().st_size for p in written) // 2).open)
    )
    capsys.readouterr()
    assert main(command(name, out, tmp_path)) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line and not PROGRESS.match(line)]
    assert len(lines) == 1, err
    err = lines[0]
    assert err.startswith(f"kilostation {name}: error: --out {out}") and "the disk is full" in err
    assert f"cannot write in {out}" in err and "run the same command again" in err
    kept = part_files(out)
    assert not [p for p in kept if p.name.endswith(".tmp")]
    assert 0 < len(kept) < len(written)
    monkeypatch.undo()
    assert main(command(name, out, tmp_path)) == 0  # resumed: every part kept reads
    assert "computed again" not in capsys.readouterr().err
    result = RESULTS[name]
    assert_frame_equal(pd.read_parquet(out / result), pd.read_parquet(whole / result))


def test_damaged_parts_are_redone_and_named(finished, tmp_path, capsys):
    out = tmp_path / "study"
    shutil.copytree(finished("swarm-study"), out)
    reference = pd.read_parquet(out / "runs.parquet")
    parts = out / "parts"
    names = sorted(path.name for path in parts.glob("*.runs.parquet"))
    truncated, empty, swapped, other = (parts / n for n in names)
    truncated.write_bytes(truncated.read_bytes()[: truncated.stat().st_size // 2])
    empty.write_bytes(b"")
    shutil.copyfile(other, swapped)  # another chunk's file in its place
    capsys.readouterr()
    assert main(command("swarm-study", out, tmp_path)) == 0
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if "computed again" in line]
    assert len(lines) == 3, err
    assert f"--out {out}: part {truncated.name} does not read as Parquet" in lines[0]
    assert f"--out {out}: part {empty.name} is empty" in lines[1]
    key = other.name.removesuffix(".runs.parquet")
    assert f"--out {out}: part {swapped.name} holds chunk {key}'s runs table" in lines[2]
    assert "Traceback" not in err
    assert_frame_equal(pd.read_parquet(out / "runs.parquet"), reference)
    redone = []
    settings = json.loads((parts / "settings.json").read_text())
    PartStore.open(
        parts, settings, ("runs", "samples"), report=redone.append
    )  # nothing left to redo
    assert redone == []

"""Every executor gives the rows of this process, bit for bit; parts make studies resumable."""

import json
import os
import signal
import socket
import threading
import time

import pandas as pd
import pytest
from pandas.testing import assert_frame_equal

from sim_backend.executors.chunks import ChunkWork, run_chunks
from sim_backend.executors.local import LocalExecutor
from sim_backend.executors.parts import PartsError, PartStore
from sim_backend.executors.ray_cluster import RayExecutor
from sim_backend.pso.config import StudyConfig as ParticleStudy
from sim_backend.pso.runs import run_study as run_particle_study
from sim_backend.study.config import Condition, StudyConfig
from sim_backend.study.runner import (
    RESULT_TABLES,
    chunk_work,
    finished_robot_ticks,
    run_study,
    total_robot_ticks,
)
from station.apps.cli import main
from tests.sim_backend.executors.faults import die_once_midway

SMALL = StudyConfig(
    algorithms=("cpvm", "s-cpvm"),
    conditions=(Condition(distance_noise=10, msg_success=0.8),),
    runs=5,
    robots=8,
    duration_s=4,
    chunk_runs=2,
)  # 2 algorithms x 3 chunks (2, 2 and 1 runs)
KEY = ["algorithm", "distance_noise", "msg_success", "run", "uid"]


@pytest.fixture(scope="module")
def in_process():
    """The small study in this process: the reference rows."""
    return run_study(SMALL)


def test_the_same_study_through_processes_and_ray_gives_identical_rows(in_process, ray_cluster):
    for executor in (LocalExecutor(workers=2), RayExecutor()):
        reports = []
        with executor:
            result = run_study(SMALL, reports.append, executor=executor)
        assert result.complete, executor.name
        assert_frame_equal(result.runs, in_process.runs)
        assert_frame_equal(result.samples, in_process.samples)
        assert sum(reports) == total_robot_ticks(SMALL), executor.name  # summed over workers


def test_a_study_under_kilombos_rules_through_processes_and_parts_gives_its_rows(tmp_path):
    study = SMALL.model_copy(update={"preset": "kilombo"})
    reference = run_study(study)
    store = PartStore.open(tmp_path, study.model_dump(mode="json"), RESULT_TABLES)
    with LocalExecutor(workers=2) as executor:
        result = run_study(study, executor=executor, store=store)
    assert result.complete and len(list(tmp_path.glob("*.runs.parquet"))) == 6
    assert_frame_equal(result.runs, reference.runs)
    assert_frame_equal(result.samples, reference.samples)
    assert not reference.runs.equals(run_study(SMALL).runs)  # the rules are not ours


def test_the_particle_study_through_ray_gives_identical_rows(ray_cluster):
    config = ParticleStudy(functions=("rastrigin",), runs=7, iterations=10, chunk_runs=3)
    with RayExecutor() as executor:
        on_ray = run_particle_study(config, executor)
    assert_frame_equal(on_ray, run_particle_study(config))


def test_a_task_whose_worker_dies_is_retried_without_duplicated_rows(
    in_process, ray_cluster, tmp_path
):
    store = PartStore.open(tmp_path / "parts", SMALL.model_dump(mode="json"), RESULT_TABLES)
    marks = tmp_path / "marks"
    marks.mkdir()
    work = [
        ChunkWork(key=w.key, item=(str(marks), w.item), work=w.work, store=w.store)
        for w in chunk_work(SMALL, store)
    ]
    reports = []
    with RayExecutor() as executor:
        tables = run_chunks(die_once_midway, work, executor, reports.append)
    assert len(list(marks.iterdir())) == len(work)  # every chunk's first worker died
    runs = pd.concat([chunk["runs"] for chunk in tables], ignore_index=True)
    assert not runs.duplicated(KEY).any()
    assert_frame_equal(runs, in_process.runs)
    assert len(list((tmp_path / "parts").glob("*.runs.parquet"))) == len(work)
    assert sum(reports) == total_robot_ticks(SMALL)  # the lost attempts are not counted twice


def test_an_interrupted_study_resumes_with_only_the_missing_chunks(in_process, tmp_path):
    settings = SMALL.model_dump(mode="json")
    store = PartStore.open(tmp_path, settings, RESULT_TABLES)
    first = run_study(
        SMALL, stop=lambda: len(list(tmp_path.glob("*.runs.parquet"))) >= 2, store=store
    )
    assert not first.complete and first.runs_finished == 4
    assert finished_robot_ticks(SMALL, store) == 4 * 8 * 124
    reports = []
    resumed = run_study(
        SMALL, reports.append, store=PartStore.open(tmp_path, settings, RESULT_TABLES)
    )
    assert resumed.complete and sum(reports) == total_robot_ticks(SMALL) - 4 * 8 * 124
    assert_frame_equal(resumed.runs, in_process.runs)
    assert_frame_equal(resumed.samples, in_process.samples)


def test_a_folder_of_other_settings_is_refused_naming_the_keys(tmp_path):
    settings = {"robots": 30, "seed": 0, "world": {"comms": {"radius_mm": 70.0}}, "runs": 4}
    other = {**settings, "robots": 31, "seed": 2, "world": {"comms": {"radius_mm": 90.0}}}
    PartStore.open(tmp_path, other)  # a folder without parts takes any settings
    PartStore.open(tmp_path, settings).write("chunk0", {"runs": pd.DataFrame({"run": [0, 1]})})
    again = PartStore.open(tmp_path, json.loads(json.dumps(settings)))  # the same: reused
    assert again.has("chunk0") and again.read("chunk0")["runs"]["run"].tolist() == [0, 1]
    with pytest.raises(PartsError) as refused:
        PartStore.open(tmp_path, other, what="--out study")
    message = str(refused.value)
    assert message.startswith("--out study: holds a study made with other settings: ")
    assert "robots (here 31, there 30); seed (here 2, there 0); " in message
    assert "world.comms.radius_mm (here 90.0, there 70.0)" in message
    assert "runs" not in message.split("settings: ")[1]


def test_the_cli_refuses_a_study_folder_of_other_settings(tmp_path, capsys):
    out = tmp_path / "study"
    base = ["swarm-study", "--out", str(out), "--algorithms", "pvm", "--conditions", "0:1"]
    assert main([*base, "--robots", "6", "--runs", "1", "--duration", "4"]) == 0
    capsys.readouterr()
    assert main([*base, "--robots", "7", "--runs", "1", "--duration", "5"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("kilostation swarm-study: error: --out")
    assert "duration_s (here 5.0, there 4.0); robots (here 7, there 6)" in err


def test_swarm_study_on_ray_writes_the_local_rows(tmp_path, ray_cluster):
    args = ["--algorithms", "cpvm", "--conditions", "0:1", "--robots", "6", "--runs", "3"]
    args += ["--duration", "4"]
    assert main(["swarm-study", "--out", str(tmp_path / "local"), *args]) == 0
    assert main(["swarm-study", "--out", str(tmp_path / "ray"), *args, "--executor", "ray"]) == 0
    for name in ("runs.parquet", "samples.parquet"):
        assert_frame_equal(
            pd.read_parquet(tmp_path / "ray" / name), pd.read_parquet(tmp_path / "local" / name)
        )


def unused_port() -> int:
    """A local port nothing listens on."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_an_unreachable_ray_address_is_one_clear_error(tmp_path, capsys):
    address = f"127.0.0.1:{unused_port()}"
    argv = ["swarm-study", "--out", str(tmp_path), "--quick", "--executor", "ray"]
    assert main([*argv, "--ray-address", address]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"kilostation swarm-study: error: --ray-address {address}: no Ray cluster answers at "
        f"{address} (Connection refused)"
    )
    assert main([*argv, "--ray-address", "head:port"]) == 2
    assert "--ray-address head:port: not a Ray address" in capsys.readouterr().err
    assert main(["swarm-study", "--out", str(tmp_path), "--ray-address", address]) == 2
    assert "--ray-address needs --executor ray" in capsys.readouterr().err
    assert not (tmp_path / "runs.parquet").exists()


def test_ctrl_c_on_ray_cancels_the_running_chunks_and_keeps_the_finished(tmp_path, ray_cluster):
    """A real SIGINT once a chunk is written: the others are cancelled, what finished is kept."""
    out = tmp_path / "study"

    def interrupt_after_the_first_part() -> None:
        while not list((out / "parts").glob("*.runs.parquet")):
            time.sleep(0.05)
        os.kill(os.getpid(), signal.SIGINT)

    sender = threading.Thread(target=interrupt_after_the_first_part, daemon=True)
    sender.start()
    argv = ["swarm-study", "--out", str(out), "--algorithms", "pvm,cpvm", "--conditions"]
    argv += ["0:1,10:0.8", "--robots", "30", "--runs", "2", "--duration", "8000"]
    status = main([*argv, "--executor", "ray"])
    sender.join(timeout=5)
    assert status == 130
    kept = len(list((out / "parts").glob("*.runs.parquet")))
    assert 1 <= kept < 4
    runs = pd.read_parquet(out / "runs.parquet")
    assert runs.groupby(["algorithm", "distance_noise", "msg_success"]).ngroups == kept
    assert f"**Interrupted**: {2 * kept} of 8 runs finished" in (out / "summary.md").read_text()

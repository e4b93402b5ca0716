"""What a study runs when its file or caller names no algorithms: the thesis's four, as
``swarm-study`` does; RW-PVM only when asked for."""

from __future__ import annotations

from sim_backend.study.config import HEADLINE_CONDITIONS, StudyConfig
from sim_backend.study.runner import study_chunks
from sim_backend.sweep.spec import parse_sweep

THESIS = ("pvm", "cpvm", "s-cpvm", "cs-cpvm")


def test_the_headline_study_runs_the_thesis_four_unless_rw_pvm_is_named():
    headline = StudyConfig(conditions=HEADLINE_CONDITIONS)
    assert headline.entries == THESIS
    assert len(study_chunks(headline)) == 4 * len(HEADLINE_CONDITIONS) * 4  # 100 runs in 25s
    assert StudyConfig(algorithms=(*THESIS, "rw-pvm")).entries[-1] == "rw-pvm"


def test_a_sweep_file_without_algorithms_studies_the_thesis_four():
    sweep = parse_sweep({"grid": {"runs": [2, 3]}}, "inline")
    assert {point.study.entries for point in sweep.points} == {THESIS}

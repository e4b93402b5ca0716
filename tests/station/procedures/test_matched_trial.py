"""The matched trial as one workflow (``station.procedures.trials.matched``): its phases in
order, the swarm let go before the simulated runs, and what a stop in each phase keeps."""

from __future__ import annotations

import json

import pytest

from sim_backend.programs import load_registry
from sim_backend.world.config import WorldConfig
from station.backend.sim import SimBackend
from station.procedures.trials.matched import (
    REAL_PHASE,
    SIMULATING_PHASE,
    MatchedHooks,
    MatchedSettings,
    match_kept_run,
    read_kept_run,
    run_matched_trial,
)
from station.procedures.trials.spec import trial_spec_from_dict

SPEC = {"program": "cpvm", "duration_s": 6.0, "sample_hz": 4, "seed": 3, "robots": {"count": 3}}


@pytest.fixture
def spec():
    return trial_spec_from_dict(SPEC)


def swarm() -> SimBackend:
    return SimBackend(WorldConfig(robots=3, seed=3), notify=lambda text: None)


def test_the_phases_come_in_order_and_the_swarm_is_let_go_before_the_simulated_runs(spec, tmp_path):
    out = tmp_path / "match"
    out.mkdir()
    (out / "match.json").write_text("{}")  # an earlier match: it must not outlive this one
    events: list[str] = []
    with swarm() as backend:

        def real_done(trial) -> None:
            events.append(f"real done, {trial.samples} samples")
            backend.close()  # the simulated runs need no swarm

        hooks = MatchedHooks(
            phase=lambda name, span_s: events.append(f"{name} {span_s:g}"),
            real_done=real_done,
            on_sample=lambda sample: events.append("sample"),
        )
        result = run_matched_trial(
            backend, spec, out, load_registry(), MatchedSettings(runs=3), hooks
        )
    steps = [event for k, event in enumerate(events) if k == 0 or event != events[k - 1]]
    assert steps[:2] == [f"{REAL_PHASE} 6", "sample"] and len(steps) == 4, steps
    assert steps[2].startswith("real done, ") and steps[3].startswith(f"{SIMULATING_PHASE} ")
    assert result.stopped_in is None and result.outcome is not None
    assert result.trial.samples > 20 and result.real.folder == out / "real"
    data = json.loads((out / "match.json").read_text())
    assert (
        data["trial"]["ensemble_runs"] == 3
        and data["trial"]["real_run"] == (out / "real").as_posix()
    )


def test_a_stop_during_the_real_run_pauses_the_swarm_and_simulates_nothing(spec, tmp_path):
    phases: list[str] = []
    samples: list[float] = []
    hooks = MatchedHooks(
        phase=lambda name, span_s: phases.append(name),
        progress=samples.append,
        stop=lambda: len(samples) >= 5,
    )
    with swarm() as backend:
        result = run_matched_trial(
            backend, spec, tmp_path, load_registry(), MatchedSettings(runs=3), hooks
        )
        assert set(backend.live.swarm.state.tolist()) == {1}  # IDLE: paused by the safe stop
    assert result.stopped_in == REAL_PHASE and result.outcome is None and phases == [REAL_PHASE]
    summary = json.loads((tmp_path / "real" / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["samples"] == result.trial.samples
    assert not (tmp_path / "ensemble").exists() and not (tmp_path / "match.json").exists()


def test_a_stop_during_the_simulated_runs_keeps_the_real_run_to_match_later(spec, tmp_path):
    phase: list[str] = []
    hooks = MatchedHooks(
        phase=lambda name, span_s: phase.append(name),
        stop=lambda: phase[-1:] == [SIMULATING_PHASE],
    )
    with swarm() as backend:
        result = run_matched_trial(
            backend, spec, tmp_path, load_registry(), MatchedSettings(runs=3), hooks
        )
    assert result.stopped_in == SIMULATING_PHASE and result.outcome is None
    assert (tmp_path / "real" / "trajectory.parquet").is_file()
    assert not (tmp_path / "match.json").exists()
    warnings: list[str] = []
    again = match_kept_run(
        trial_spec_from_dict({**SPEC, "duration_s": 8.0}),
        read_kept_run(tmp_path),
        tmp_path / "again",
        load_registry(),
        MatchedSettings(runs=3),
        MatchedHooks(notify=warnings.append),
        spec_name="later.toml",
    )
    assert again.stopped_in is None and (tmp_path / "again" / "real" / "summary.json").is_file()
    assert warnings == ["warning: later.toml differs from the spec the kept run ran in: duration_s"]

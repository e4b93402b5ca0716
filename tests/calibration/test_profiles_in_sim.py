"""Robot profiles in the simulator: simulated robots move like the measured ones, so a
simulated trial follows the lab's run more closely with the lab's profiles than without."""

from __future__ import annotations

import numpy as np
import pytest

from sim_backend.programs import load_registry
from sim_backend.programs.stand_in import stand_in_hex
from sim_backend.world.config import MotionConfig, WorldConfig
from station.backend import BackendError
from station.backend.sim import SimBackend
from station.procedures.calibration.motors import MotorOptions, calibrate_motors
from station.procedures.calibration.session import Session

from .rigs import robot_backend

UIDS = list(range(1, 7))
TRIAL_S = 24.0


@pytest.fixture
def square_registry(tmp_path):
    """The square program in a program folder (tmp_path / "programs") and the registry."""
    folder = tmp_path / "programs"
    folder.mkdir()
    (folder / "square.hex").write_text(stand_in_hex("square"))
    (folder / "square.toml").write_text(
        'name = "square"\nhex = "square.hex"\ncontroller = "tests.calibration.square:Square"\n'
    )
    return load_registry([folder], environ={})


def trial(backend, registry) -> np.ndarray:
    """Run the square program for TRIAL_S lab seconds; where every robot ends (robots, 2)."""
    backend.upload(registry.get("square").program)
    backend.run(0.2)
    backend.clock.wait(TRIAL_S)
    x, y, _ = backend.live.poses()
    return np.column_stack([x, y])


def test_a_trial_with_the_labs_profiles_follows_the_lab_more_closely(tmp_path, square_registry):
    lab = tmp_path / "lab"
    registry = square_registry
    with robot_backend(UIDS, seed=6, registry=registry) as real:
        options = MotorOptions(arena_mm=(1113.0, 889.0))
        program = registry.get("calibration").program
        calibrate_motors(real, program, Session(lab, notify=lambda text: None), options)
        x, y, theta = real.live.poses()
        start = np.column_stack([x, y, theta])
        lab_end = trial(real, registry)
    world = WorldConfig(robots=len(UIDS), seed=6, motion=MotionConfig(preset="kilobot"))
    with SimBackend(world, poses=start, profiles=lab, registry=registry) as profiled:
        assert list(profiled.uids) == UIDS
        with_profiles = trial(profiled, registry)
    with SimBackend(world, uids=UIDS, poses=start, registry=registry) as plain:
        without = trial(plain, registry)
    off_with = np.hypot(*(with_profiles - lab_end).T)
    off_without = np.hypot(*(without - lab_end).T)
    assert off_with.mean() < 0.5 * off_without.mean(), (off_with, off_without)


def test_a_profile_folder_that_is_not_one_is_one_error(tmp_path):
    with pytest.raises(BackendError, match="--profiles: lab .*: no profiles/ folder"):
        SimBackend(WorldConfig(robots=2), profiles=tmp_path)


def hand_profile(uid: int, speed_mm_s: float):
    """A motors section as calibration writes it, with made-up figures."""
    from calibration.profiles import MotorProfile, PivotFit, Provenance, StraightFit

    pivot = PivotFit(slope=1.5, intercept=-52.5, low=50.0, high=80.0)  # 45 deg/s at 65
    return MotorProfile(
        turn_left=65, turn_right=65, straight_left=60, straight_right=60,
        target_turn_deg_s=45.0, target_speed_mm_s=10.0,
        left_deg_s=45.0, right_deg_s=45.0, speed_mm_s=speed_mm_s, drift_deg_10cm=0.0,
        reachable=True, left=pivot, right=pivot,
        straight=StraightFit(speed=(-2.0, 0.1, 0.1), drift=(0.0, 0.1, -0.1),
                             low=(50.0, 50.0), high=(70.0, 70.0)),
        provenance=Provenance(measured_at="2026-01-01T00:00:00+00:00", backend="sim"),
    )  # fmt: skip


def test_trial_run_takes_a_labs_profiles_on_the_sim_backend_only(tmp_path, capsys, square_registry):
    import pandas as pd

    from calibration.profiles import save_section
    from station.apps.cli import main

    lab = tmp_path / "lab"
    for uid in (4, 9):
        save_section(lab, uid, motors=hand_profile(uid, 10.0 if uid == 4 else 20.0))
    spec = tmp_path / "trial.toml"
    spec.write_text(
        'program = "square"\nduration_s = 4\nsample_hz = 2\nseed = 3\n[robots]\ncount = 2\n'
        '[placement]\nkind = "explicit"\nposes = [[-100.0, 0.0, 0.0], [100.0, 0.0, 0.0]]\n'
        '[[start]]\ncommand = "run"\nduration_s = 0.2\n'
    )
    programs = tmp_path / "programs"
    args = ["trial", "run", str(spec), "--out", str(tmp_path / "out"), "--programs", str(programs)]
    assert main([*args, "--backend", "sim", "--profiles", str(lab)]) == 0
    trajectory = pd.read_parquet(tmp_path / "out" / "trajectory.parquet")
    assert sorted(trajectory["uid"].unique()) == [4, 9]  # the profiles' robots
    last = trajectory[trajectory["t_s"] == trajectory["t_s"].max()].set_index("uid")
    assert last.loc[9, "x_mm"] - 100 > 1.6 * (last.loc[4, "x_mm"] + 100)  # 9 twice as fast
    assert main([*args, "--backend", "virtual", "--profiles", str(lab)]) == 2
    assert "--profiles is for the sim backend" in capsys.readouterr().err


def test_trial_match_simulates_the_robots_as_the_labs_profiles_measured_them(
    tmp_path, square_registry
):
    """A "real" run of robots a lab measured (uid 9 twice as fast as uid 4), matched with the
    lab's profiles and without: with them, the simulator assumes uid 9's speed and its copies
    follow it; without, they drive at the preset's speed and uid 9 leaves their envelope."""
    import json

    from calibration.profiles import save_section
    from station.apps.cli import main

    lab = tmp_path / "lab"
    for uid in (4, 9):
        save_section(lab, uid, motors=hand_profile(uid, 10.0 if uid == 4 else 20.0))
    spec = tmp_path / "trial.toml"
    spec.write_text(
        'program = "square"\nduration_s = 12\nsample_hz = 4\nseed = 3\n[robots]\ncount = 2\n'
        '[placement]\nkind = "explicit"\nposes = [[-200.0, 0.0, 0.0], [100.0, 0.0, 0.0]]\n'
        '[[start]]\ncommand = "run"\nduration_s = 0.2\n'
    )  # first seen 0.2 s after RUN, so the copies start at most 4 mm ahead
    programs = ["--programs", str(tmp_path / "programs")]
    real = tmp_path / "real"
    run = [
        "trial",
        "run",
        str(spec),
        "--backend",
        "sim",
        "--profiles",
        str(lab),
        "--out",
        str(real),
    ]
    assert main([*run, *programs]) == 0
    matches = {}
    for name, extra in (("with", ["--profiles", str(lab)]), ("without", [])):
        out = tmp_path / name
        argv = ["trial", "match", str(spec), "--real-from", str(real), "--runs", "6"]
        assert main([*argv, "--out", str(out), *programs, *extra]) == 0
        matches[name] = json.loads((out / "match.json").read_text())
    with_, without = matches["with"], matches["without"]
    assert with_["trial"]["profiled_uids"] == [4, 9] and without["trial"]["profiled_uids"] == []
    assert "profiles of lab" in with_["trial"]["motion_model"]
    assumed = {r["uid"]: r["straight_assumed"] for r in with_["motion"]["robots"]}
    assert assumed[9] == pytest.approx(2 * assumed[4], rel=0.05), assumed
    inside = {
        name: {r["uid"]: r["share_inside"] for r in m["envelope"]["robots"]}
        for name, m in matches.items()
    }
    assert inside["with"][9] > 0.9 and inside["without"][9] < 0.5, inside


def test_a_matched_trial_with_the_labs_profiles_diverges_less(tmp_path, square_registry):
    """Calibrate a lab's robots, run a trial on them, and match it twice: the ensemble of
    robots as the calibration measured them stays closer to the real run than the preset's."""
    from station.procedures.trials.match import read_real_run
    from station.procedures.trials.matched import MatchedSettings, match_recorded
    from station.procedures.trials.profiles import load_lab_profiles
    from station.procedures.trials.runner import run_trial
    from station.procedures.trials.spec import trial_spec_from_dict

    lab, registry = tmp_path / "lab", square_registry
    spec = trial_spec_from_dict(
        {
            "program": "square",
            "duration_s": TRIAL_S,
            "sample_hz": 4,
            "seed": 6,
            "robots": {"count": len(UIDS)},
            "start": [{"command": "run", "duration_s": 0.2}],
        }
    )
    with robot_backend(UIDS, seed=6, registry=registry) as backend:
        options = MotorOptions(arena_mm=(1113.0, 889.0))
        program = registry.get("calibration").program
        calibrate_motors(backend, program, Session(lab, notify=lambda text: None), options)
        run_trial(backend, spec, tmp_path / "real", registry=registry, poses_at_run=True)
    real = read_real_run(tmp_path / "real")
    divergence = {}
    for name, profiles in (("with", load_lab_profiles(lab)), ("without", None)):
        settings = MatchedSettings(runs=8, profiles=profiles)
        outcome = match_recorded(spec, real, tmp_path / name, registry, settings).outcome
        envelope = outcome.result.envelope
        divergence[name] = (envelope.swarm_share_inside, envelope.robots.median_distance_mm)
    (inside_with, distance_with), (inside_without, distance_without) = divergence.values()
    assert inside_with > inside_without, divergence
    assert np.median(distance_with) < 0.5 * np.median(distance_without), divergence

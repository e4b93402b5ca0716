"""Trial specs: what a user writes, what is refused and how the refusal names the key."""

from __future__ import annotations

import typing

import pytest
from hypothesis import given
from hypothesis import strategies as st

from station.backend import COMMANDS
from station.procedures.trials.spec import (
    CommandName,
    TrialSpecError,
    load_trial_spec,
    trial_spec_from_dict,
)

GOOD = """
program = "s-cpvm"
duration_s = 30
sample_hz = 5
seed = 4

[robots]
count = 12

[field]
kind = "image"
image = "maps/dark-corner.png"

[placement]
kind = "grid"
spacing_mm = 50

[[start]]
command = "wakeup"
duration_s = 2

[[start]]
command = "run"

[[end]]
command = "pause"
duration_s = 3

[sim]
distance_noise_mm = 10
msg_success = 0.8
motion_preset = "kilobot"
controller = { classify = "step" }
"""


def write(tmp_path, text: str, name: str = "trial.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_a_full_spec_reads_with_paths_relative_to_its_file(tmp_path):
    spec = load_trial_spec(write(tmp_path, GOOD))
    assert spec.program == "s-cpvm" and spec.duration_s == 30 and spec.robot_count == 12
    assert [(s.command, s.duration_s) for s in spec.start] == [("wakeup", 2.0), ("run", 1.0)]
    assert [(s.command, s.duration_s) for s in spec.end] == [("pause", 3.0)]
    assert spec.field.image == str(tmp_path / "maps" / "dark-corner.png")
    assert spec.sim.controller == {"classify": "step"} and spec.sim.msg_success == 0.8
    assert spec.sample_interval_s == pytest.approx(0.2)


def test_defaults_run_at_the_start_and_pause_at_the_end():
    spec = trial_spec_from_dict({"program": "pvm", "duration_s": 5})
    assert [s.command for s in spec.start] == ["run"] and [s.command for s in spec.end] == ["pause"]
    assert spec.placement.kind == "random" and spec.field.kind == "parabolic"


@pytest.mark.parametrize(
    ("text", "named"),
    [
        (
            'program = "pvm"\nduration_s = 5\nsampel_hz = 3\n',
            "sampel_hz: Extra inputs are not permitted",
        ),
        (
            'program = "pvm"\nduration_s = 5\n[robots]\ncont = 3\n',
            "robots.cont: Extra inputs are not permitted",
        ),
        ('program = "pvm"\n', "duration_s: Field required"),
        ('program = "pvm"\nduration_s = -2\n', "duration_s: Input should be greater than 0"),
        ('program = "pvm"\nduration_s = 5\n[sim]\nmsg_success = 1.5\n', "sim.msg_success"),
        (
            'program = "pvm"\nduration_s = 5\n[[start]]\ncommand = "pause"\n',
            "start: the start commands must include 'run'",
        ),
        (
            'program = "pvm"\nduration_s = 5\n[[start]]\ncommand = "jump"\n',
            "start[0].command: Input should be 'run'",
        ),
        (
            'program = "pvm"\nduration_s = 5\n[robots]\ncount = 3\nuids = [1, 2, 3]\n',
            "give one of count, uids or roster, not count and uids",
        ),
        (
            'program = "pvm"\nduration_s = 5\n[placement]\nkind = "explicit"\n',
            "kind 'explicit' needs poses",
        ),
        (
            'program = "pvm"\nduration_s = 5\n[robots]\ncount = 3\n'
            '[placement]\nkind = "explicit"\nposes = [[0, 0, 0]]\n',
            "placement.poses: 1 poses for 3 robots",
        ),
        ('program = "pvm"\nduration_s = 5\n[field]\nkind = "image"\n', "needs image"),
        (
            'program = "pvm"\nduration_s = 5\n[sim]\ndistance_noise_mm = inf\n',
            "sim.distance_noise_mm: Input should be a finite number",
        ),
        (
            'program = "pvm"\nduration_s = 5\n[field]\nimage_scale = inf\n',
            "field.image_scale: Input should be a finite number",
        ),
        (
            'program = "pvm"\nduration_s = 5\n[robots]\ncount = 1\n'
            '[placement]\nkind = "explicit"\nposes = [[0, nan, 0]]\n',
            "placement.poses[0][1]: is not a number (NaN)",
        ),
    ],
)
def test_a_wrong_key_or_value_is_one_error_naming_file_and_key(tmp_path, text, named):
    path = write(tmp_path, text)
    with pytest.raises(TrialSpecError) as caught:
        load_trial_spec(path)
    message = str(caught.value)
    assert message.startswith(f"trial spec {path}: ") and named in message and "\n" not in message


def test_a_file_that_is_not_utf8_or_not_toml_or_absent_is_named(tmp_path):
    latin = tmp_path / "latin.toml"
    latin.write_bytes('program = "caf\xe9"\nduration_s = 5\n'.encode("latin-1"))
    with pytest.raises(TrialSpecError, match=r"latin\.toml: line 1: not UTF-8 text \(byte 0xe9\)"):
        load_trial_spec(latin)
    with pytest.raises(TrialSpecError, match=r"broken\.toml: not valid TOML"):
        load_trial_spec(write(tmp_path, "program = \n", "broken.toml"))
    with pytest.raises(
        TrialSpecError, match=r"cannot read trial spec .*absent\.toml: No such file"
    ):
        load_trial_spec(tmp_path / "absent.toml")


def test_the_spec_knows_every_robot_command_and_no_other():
    assert set(typing.get_args(CommandName)) == set(COMMANDS)


@given(
    duration=st.floats(min_value=0.01, max_value=1e6),
    rate=st.floats(min_value=0.01, max_value=100),
    count=st.integers(1, 10_000),
)
def test_valid_numbers_round_trip_through_the_model(duration, rate, count):
    spec = trial_spec_from_dict(
        {"program": "cpvm", "duration_s": duration, "sample_hz": rate, "robots": {"count": count}}
    )
    again = trial_spec_from_dict(spec.model_dump(mode="json"))
    assert again == spec and again.sample_interval_s == pytest.approx(1 / rate)

"""Simulation files and settings a user writes: wrong bytes, NaN, negative seeds, too-short studies."""

import pytest
from pydantic import ValidationError

from sim_backend.errors import SimError
from sim_backend.pso.config import load_study_config
from sim_backend.study.config import Condition, StudyConfig
from sim_backend.virtual_lab.config import VirtualLabConfig
from sim_backend.world.config import ConfigError, WorldConfig, load_world_config
from sim_backend.world.kilombo import load_kilombo

LATIN1 = "robots = 5 # r\xe9glage\n".encode("latin-1")


@pytest.mark.parametrize(
    ("load", "name", "error"),
    [
        (load_world_config, "world.toml", ConfigError),
        (load_kilombo, "kilombo.json", ConfigError),
        (load_study_config, "study.toml", SimError),
    ],
)
def test_a_file_that_is_not_utf8_is_one_error_naming_the_file_and_line(tmp_path, load, name, error):
    path = tmp_path / name
    path.write_bytes(b"\n" + LATIN1)
    with pytest.raises(error, match=rf"{name}: line 2: not UTF-8 text \(byte 0xe9\)"):
        load(path)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("seed = -1\n", "seed: Input should be greater than or equal to 0"),
        ("[comms]\nradius_mm = nan\n", r"comms.radius_mm: is not a number \(NaN\)"),
        ("[light]\nnoise_sd = inf\n", "light.noise_sd: Input should be a finite number"),
        ("world = 3\n", "Input should be a valid dictionary"),
    ],
)
def test_world_files_refuse_negative_seeds_and_non_finite_numbers(tmp_path, text, message):
    """A negative seed used to fail deep inside numpy; NaN passed every bound."""
    path = tmp_path / "world.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message) as caught:
        load_world_config(path)
    assert str(path) in str(caught.value)


def test_kilombo_files_refuse_negative_seeds_and_nan(tmp_path):
    path = tmp_path / "kilombo.json"
    path.write_text('{"randSeed": -4}')
    with pytest.raises(ConfigError, match="randSeed: Input should be greater than or equal to 0"):
        load_kilombo(path)
    path.write_text('{"commsRadius": NaN}')
    with pytest.raises(ConfigError, match=r"commsRadius: is not a number \(NaN\)"):
        load_kilombo(path)


def test_seeds_and_rates_of_the_other_models_are_checked():
    with pytest.raises(ValidationError, match="seed"):
        StudyConfig(seed=-1)
    with pytest.raises(ValidationError, match="seed"):
        VirtualLabConfig(seed=-1)
    with pytest.raises(ValidationError, match="finite"):
        Condition(distance_noise=float("nan"), msg_success=1.0)
    assert WorldConfig(seed=2**70).seed == 2**70  # numpy takes any non-negative integer


def test_a_swarm_study_too_short_for_its_samples_is_refused_before_it_runs():
    """1 s holds 31 ticks, too few for 101 distinct samples: the summary used to crash at the end."""
    with pytest.raises(ValidationError, match=r"duration_s\n.*at least 3.23 s: 101 samples"):
        StudyConfig(duration_s=1.0)
    assert StudyConfig(duration_s=1.0, samples=31).duration == 1.0
    assert StudyConfig(duration_s=3.3).duration == 3.3

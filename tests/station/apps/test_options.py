"""station.apps.options: number validators, model errors that name options, limits that match the models."""

import argparse

import pytest

from ohc_protocol.clock import MAX_SCALE
from ohc_protocol.upload import UploadConfig
from sim_backend.study.config import StudyConfig as SwarmStudyConfig
from sim_backend.virtual_lab.config import VirtualLabConfig
from sim_backend.virtual_lab.lab import LiveLabConfig
from sim_backend.world.config import WorldConfig
from sim_backend.world.kilombo import KilomboFile
from station.apps.commands.ohc import UPLOAD_OPTIONS
from station.apps.options import (
    MAX_CAMERA_FPS,
    MAX_LAB_ROBOTS,
    MAX_PACKET_GAP_MS,
    MAX_TIME_SCALE,
    MAX_WORLD_ROBOTS,
    NumberList,
    OptionError,
    build_model,
    integer,
    milliseconds,
    non_negative_float,
    positive_seconds,
    probability,
)


def upper_limit(model, field: str) -> float:
    """The ``le`` bound of a pydantic field."""
    return next(m.le for m in model.model_fields[field].metadata if hasattr(m, "le"))


def test_the_limits_named_once_match_the_models():
    assert upper_limit(WorldConfig, "robots") == MAX_WORLD_ROBOTS
    assert upper_limit(SwarmStudyConfig, "robots") == MAX_WORLD_ROBOTS
    assert upper_limit(KilomboFile, "nBots") == MAX_WORLD_ROBOTS
    assert upper_limit(VirtualLabConfig, "robots") == MAX_LAB_ROBOTS
    assert upper_limit(UploadConfig, "packet_gap_s") * 1000 == MAX_PACKET_GAP_MS
    assert upper_limit(LiveLabConfig, "time_scale") == MAX_TIME_SCALE == MAX_SCALE
    assert upper_limit(LiveLabConfig, "camera_fps") == MAX_CAMERA_FPS


@pytest.mark.parametrize(
    ("check", "text", "message"),
    [
        (positive_seconds, "0", "must be a number of seconds > 0 and <= 1e+07, got '0'"),
        (positive_seconds, "nan", "must be a number of seconds > 0"),
        (probability, "1.01", "must be a number in 0..1, got '1.01'"),
        (integer(1), "2.5", "must be an integer >= 1, got '2.5'"),
        (integer(1), str(2**63), "(at most 9223372036854775807)"),
        (integer(0, 255, what="a motor value"), "256", "must be a motor value in 0..255"),
    ],
)
def test_a_refusal_says_what_the_option_takes(check, text, message):
    with pytest.raises(argparse.ArgumentTypeError) as caught:
        check(text)
    assert message in str(caught.value)


def test_values_come_back_in_the_unit_the_program_uses():
    assert milliseconds("130") == pytest.approx(0.130)
    assert integer(0, 255, base=0)("0x10") == 16
    assert NumberList(non_negative_float)("0, 0.5,2") == (0.0, 0.5, 2.0)
    with pytest.raises(argparse.ArgumentTypeError, match="comma-separated numbers"):
        NumberList(non_negative_float)("0,,1")


def test_model_errors_name_the_option_not_the_field():
    """Building UploadConfig from --gap-ms used to report 'packet_gap_s'."""
    with pytest.raises(OptionError) as caught:
        build_model(UploadConfig, {"packet_gap_s": 20.0, "duration_s": 0.0}, options=UPLOAD_OPTIONS)
    message = str(caught.value)
    assert message.startswith("--gap-ms: Input should be less than or equal to 10")
    assert "--time: Input should be greater than 0" in message
    assert "packet_gap_s" not in message and "duration_s" not in message


def test_fields_from_a_file_are_named_by_file_and_key():
    values = {"robots": 0, "comms": {"msg_success": 3.0}}
    with pytest.raises(OptionError) as caught:
        build_model(
            WorldConfig,
            values,
            options={"comms.msg_success": "--msg-success"},
            source="world file w.toml",
        )
    assert str(caught.value) == (
        "--msg-success: Input should be less than or equal to 1; "
        "world file w.toml: robots: Input should be greater than or equal to 1"
    )

"""User files: any fault (unreadable, wrong bytes, bad syntax, wrong values) is the caller's error type."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import BaseModel, ConfigDict, Field

from ohc_protocol.files import (
    field_path,
    load_json_file,
    load_toml_file,
    parse_json,
    parse_toml,
    read_text_file,
    validate_file,
)


class FileFault(Exception):
    """Stands for a package's user-error class (RosterError, ConfigError, ...)."""


class Entry(BaseModel):
    model_config = ConfigDict(extra="forbid")

    tag: int = Field(ge=0)


class Listing(BaseModel):
    model_config = ConfigDict(extra="forbid")

    robot: list[Entry]


def test_a_byte_that_is_not_utf8_names_the_file_and_line(tmp_path):
    path = tmp_path / "roster.toml"
    path.write_bytes(b"[[robot]]\ntag = 1 # caf\xe9\n")
    with pytest.raises(
        FileFault, match=r"roster file .*roster.toml: line 2: not UTF-8 text \(byte 0xe9\)"
    ):
        read_text_file(path, what="roster file", error=FileFault)


def test_a_missing_file_or_a_folder_is_the_callers_error(tmp_path):
    with pytest.raises(FileFault, match=r"cannot read world file .*absent.toml: No such file"):
        load_toml_file(tmp_path / "absent.toml", what="world file", error=FileFault)
    with pytest.raises(FileFault, match=r"cannot read world file .*: Is a directory"):
        load_toml_file(tmp_path, what="world file", error=FileFault)


def test_syntax_errors_name_the_line(tmp_path):
    toml = tmp_path / "a.toml"
    toml.write_text("a = 1\nb = [1,, 2]\n")
    with pytest.raises(FileFault, match=r"a.toml: not valid TOML: .*line 2"):
        load_toml_file(toml, what="study configuration", error=FileFault)
    json = tmp_path / "a.json"
    json.write_text('{"a": 1,\n "b": }')
    with pytest.raises(FileFault, match=r"a.json: not valid JSON: line 2, column 7"):
        load_json_file(json, what="calibration file", error=FileFault)


def test_nesting_deeper_than_the_parser_follows_is_one_line():
    """Thousands of nested arrays made tomllib and json raise RecursionError."""
    with pytest.raises(FileFault, match=r"^spec a.toml: not readable TOML: nested too deeply"):
        parse_toml("x = " + "[" * 3000 + "]" * 3000, "a.toml", what="spec", error=FileFault)
    with pytest.raises(FileFault, match=r"^record a.json: not readable JSON: nested too deeply"):
        parse_json("[" * 100_000 + "]" * 100_000, "a.json", what="record", error=FileFault)


def test_wrong_values_name_every_key(tmp_path):
    path = tmp_path / "r.toml"
    with pytest.raises(FileFault) as caught:
        validate_file(
            Listing,
            {"robot": [{"tag": 1}, {"tag": -1, "colour": 2}]},
            path,
            what="roster file",
            error=FileFault,
        )
    message = str(caught.value)
    assert message.startswith(f"roster file {path}: ")
    assert "robot[1].tag: Input should be greater than or equal to 0" in message
    assert "robot[1].colour: Extra inputs are not permitted" in message


def test_field_paths_read_like_the_file():
    assert field_path(("robot", 0, "tag")) == "robot[0].tag"
    assert field_path(("comms", "radius_mm")) == "comms.radius_mm"
    assert field_path(()) == ""


@settings(max_examples=60, deadline=None)
@given(st.binary(max_size=64))
def test_any_bytes_load_or_raise_the_callers_error(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("any") / "file"
    path.write_bytes(data)
    for load in (load_toml_file, load_json_file):
        try:
            value = load(path, what="file", error=FileFault)
        except FileFault as error:
            assert str(path) in str(error) and "\n" not in str(error)
        else:
            if value is not None:
                try:
                    validate_file(Listing, value, path, what="file", error=FileFault)
                except FileFault as error:
                    assert str(path) in str(error)

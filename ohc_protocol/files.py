"""Reading the files a user names: any fault is one line naming the file (and line, if known).

Every package reads user files (rosters, calibrations, layouts, world and study TOML,
kilombo.json, profiles, lab-folder records, study settings, Intel-HEX programs) through these
functions (``parse_toml`` / ``parse_json`` for text already read, e.g. a file's metadata); this is the lowest package, so
every other one may import it. Each function takes ``what`` (the kind of file, for the
message: "roster file") and ``error`` (the caller's user-error class: ``RosterError``,
``ConfigError``...), so a fault is raised as the caller's own error type::

    data = load_toml_file(path, what="roster file", error=RosterError)
    roster = validate_file(RosterFile, data, path, what="roster file", error=RosterError)

A file that cannot be opened, is not text in its encoding, does not parse, or does not fit
its model raises ``error`` with a message such as ``roster file r.toml: line 3: not UTF-8
text (byte 0xff)`` or ``roster file r.toml: robot[0].tag: Input should be ...``.
"""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError
from pydantic_core import ErrorDetails

Model = TypeVar("Model", bound=BaseModel)
TOO_DEEP = "nested too deeply"
ErrorType = type[Exception]


def read_text_file(
    path: str | Path, *, what: str, error: ErrorType, encoding: str = "utf-8"
) -> str:
    """The text of a user file; a missing or unreadable file or a wrong byte raises ``error``."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as problem:
        reason = problem.strerror or type(problem).__name__
        raise error(f"cannot read {what} {path}: {reason}") from None
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as problem:
        line = data[: problem.start].count(b"\n") + 1
        byte = data[problem.start]
        raise error(
            f"{what} {path}: line {line}: not {encoding.upper()} text (byte 0x{byte:02x})"
        ) from None


def parse_toml(text: str, path: str | Path, *, what: str, error: ErrorType) -> dict[str, Any]:
    """TOML text read from ``path`` as a dict; a syntax error, or nesting deeper than the
    parser can follow, raises ``error`` naming the file."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as problem:
        raise error(f"{what} {path}: not valid TOML: {problem}") from None
    except RecursionError:
        raise error(
            f"{what} {path}: not readable TOML: {TOO_DEEP} (arrays or tables inside one another)"
        ) from None


def parse_json(text: str | bytes, path: str | Path, *, what: str, error: ErrorType) -> Any:
    """JSON text read from ``path`` (a file, or a field of one) as its value; a syntax error
    names the line and column, nesting deeper than the parser can follow says so."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as problem:
        raise error(
            f"{what} {path}: not valid JSON: line {problem.lineno}, column {problem.colno}: "
            f"{problem.msg}"
        ) from None
    except UnicodeDecodeError as problem:
        raise error(f"{what} {path}: not valid JSON: not UTF-8 text ({problem.reason})") from None
    except RecursionError:
        raise error(
            f"{what} {path}: not readable JSON: {TOO_DEEP} (arrays or objects inside one another)"
        ) from None


def load_toml_file(path: str | Path, *, what: str, error: ErrorType) -> dict[str, Any]:
    """A TOML file as a dict; a syntax error names the file and the parser's line and column."""
    return parse_toml(read_text_file(path, what=what, error=error), path, what=what, error=error)


def load_json_file(path: str | Path, *, what: str, error: ErrorType) -> Any:
    """A JSON file's value; a syntax error names the file, line and column."""
    return parse_json(read_text_file(path, what=what, error=error), path, what=what, error=error)


def validate_file(
    model: type[Model], data: Any, path: str | Path, *, what: str, error: ErrorType
) -> Model:
    """``data`` (read from ``path``) as a ``model``; wrong keys or values raise ``error`` naming each."""
    try:
        return model.model_validate(data)
    except ValidationError as problem:
        raise error(f"{what} {path}: {describe_problems(problem)}") from None
    except RecursionError:
        raise error(f"{what} {path}: values {TOO_DEEP}") from None


def field_path(loc: tuple[int | str, ...]) -> str:
    """A pydantic error location as a user reads it in a file: ``robot[0].tag``, ``comms.radius``."""
    text = ""
    for part in loc:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def describe_problems(
    error: ValidationError | Iterable[ErrorDetails],
    name: Callable[[tuple[int | str, ...]], str] = field_path,
) -> str:
    """Every problem of a validation error (or some of its ``errors()``) on one line, each
    located by ``name(loc)``."""
    items = error.errors() if isinstance(error, ValidationError) else error
    problems = []
    for item in items:
        message = item["msg"].removeprefix("Value error, ")
        if _is_nan(item.get("input")):
            message = "is not a number (NaN)"  # not "should be <= 1000000", which NaN also fails
        where = name(tuple(item["loc"]))
        problems.append(f"{where}: {message}" if where else message)
    return "; ".join(problems)


def _is_nan(value: Any) -> bool:
    """True for a float NaN (TOML's ``nan``, JSON's ``NaN``), which fails every bound."""
    return isinstance(value, float) and math.isnan(value)

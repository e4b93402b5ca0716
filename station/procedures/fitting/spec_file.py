"""A trial spec written back as TOML (the fitted spec, ``FIT/trial.toml``): the spec's own keys,
unset ones left out, read back by ``load_trial_spec`` to the same spec."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from station.procedures.trials.spec import TrialSpec


def toml_value(value: Any) -> str:
    """One TOML value: a string, bool, number or array of them."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"TOML cannot hold {value}")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a TOML basic string
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise ValueError(f"no TOML for {value!r}")


def _key(name: str) -> str:
    return name if name.replace("_", "").replace("-", "").isalnum() else json.dumps(name)


def toml_lines(data: dict[str, Any], prefix: str = "") -> list[str]:
    """A table's lines: its plain keys, then its sub-tables and arrays of tables."""
    lines = [f"{_key(k)} = {toml_value(v)}" for k, v in data.items() if _plain(v)]
    for key, value in data.items():
        name = f"{prefix}{_key(str(key))}"
        if isinstance(value, dict):
            inner = {k: v for k, v in value.items() if v is not None}
            lines += ["", f"[{name}]", *toml_lines(inner, f"{name}.")]
        elif _tables(value):
            for item in value:
                lines += ["", f"[[{name}]]", *toml_lines(item, f"{name}.")]
    return lines


def _plain(value: Any) -> bool:
    return value is not None and not isinstance(value, dict) and not _tables(value)


def _tables(value: Any) -> bool:
    return isinstance(value, list | tuple) and bool(value) and isinstance(value[0], dict)


def write_spec(spec: TrialSpec, path: str | Path) -> Path:
    """The spec as a TOML file at ``path``."""
    data = spec.model_dump(mode="json", exclude_none=True)
    path = Path(path)
    path.write_text("\n".join(toml_lines(data)).lstrip("\n") + "\n")
    return path

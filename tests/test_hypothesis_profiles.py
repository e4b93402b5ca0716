"""The hypothesis profiles: a CI run tests the same examples every time, a developer's explores."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# One property with its own max_examples, run under the profile tests/conftest.py loads.
SCRIPT = """
import json
import tests.conftest
from hypothesis import given, settings, strategies as st
seen = []
@settings(max_examples=7)
@given(st.integers(0, 2**64))
def draw(n):
    seen.append(n)
draw()
print(json.dumps({"profile": settings.get_current_profile_name(), "seen": seen}))
"""


def run(tmp_path: Path, **env: str) -> dict:
    environ = {k: v for k, v in os.environ.items() if k not in ("CI", "HYPOTHESIS_PROFILE")}
    environ.update(env, PYTHONPATH=str(ROOT))
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT], cwd=tmp_path, env=environ, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_ci_runs_the_same_examples_every_time(tmp_path):
    first, second = run(tmp_path, CI="true"), run(tmp_path, CI="true")
    assert first["profile"] == "ci" and len(first["seen"]) == 7
    assert second["seen"] == first["seen"]


def test_a_developer_run_explores_new_examples(tmp_path):
    first, second = run(tmp_path), run(tmp_path)
    assert first["profile"] == "dev" and len(first["seen"]) == 7
    # Both start from the simplest example (0); the rest are fresh random draws of 65 bits.
    assert second["seen"] != first["seen"]


def test_hypothesis_profile_overrides_ci(tmp_path):
    assert run(tmp_path, CI="true", HYPOTHESIS_PROFILE="dev")["profile"] == "dev"


def test_an_unknown_profile_is_named():
    from tests.conftest import profile_name

    with pytest.raises(pytest.UsageError, match="HYPOTHESIS_PROFILE='fast'"):
        profile_name({"HYPOTHESIS_PROFILE": "fast"})

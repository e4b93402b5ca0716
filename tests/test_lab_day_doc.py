"""docs/lab-day.md cannot rot silently: its command lines still parse, its runnable Python
blocks run (on a recording made here) and print what the page says they print."""

from __future__ import annotations

import contextlib
import io
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from station.apps.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "lab-day.md"
TEXT = DOC.read_text()
BLOCK = re.compile(r"(<!-- runnable -->\n)?```(\w+)\n(.*?)```", re.S)


def blocks() -> list[tuple[bool, str, str, bool]]:
    """Every fenced block: (marked runnable, language, code, right after the block before)."""
    found, end = [], None
    for match in BLOCK.finditer(TEXT):
        mark, lang, code = match.groups()
        adjacent = end is not None and not TEXT[end : match.start()].strip()
        found.append((bool(mark), lang, code, adjacent))
        end = match.end()
    return found


def command_lines() -> list[list[str]]:
    """The arguments of every ``kilostation`` line of the page's sh blocks."""
    lines = []
    for _, lang, code, _ in blocks():
        if lang == "sh":
            for line in code.replace("\\\n", " ").splitlines():
                words = shlex.split(line)
                if words and words[0] == "kilostation":
                    lines.append(words[1:])
    return lines


def test_the_readme_links_the_page():
    assert "docs/lab-day.md" in (ROOT / "README.md").read_text()


def test_every_command_line_of_the_page_parses():
    lines = command_lines()
    assert len(lines) >= 10
    parser = build_parser()
    for words in lines:
        try:
            parser.parse_args(words)
        except SystemExit:  # pragma: no cover - argparse printed why
            pytest.fail(f"kilostation {shlex.join(words)} does not parse")


@pytest.fixture(scope="module")
def day(tmp_path_factory) -> Path:
    """A folder with day/trial/trial.rrd, from a short simulated trial."""
    root = tmp_path_factory.mktemp("day")
    spec = root / "trial.toml"
    spec.write_text('program = "s-cpvm"\nduration_s = 3\nsample_hz = 5\n[robots]\ncount = 3\n')
    out = root / "day" / "trial"
    argv = ["trial", "run", str(spec), "--backend", "sim", "--out", str(out)]
    subprocess.run([sys.executable, "-m", "station.apps.cli", *argv], check=True, cwd=ROOT)
    return root


def runnable() -> list[tuple[str, str | None]]:
    """The runnable Python blocks, each with the text block right after it (its output) or None."""
    found = []
    everything = blocks()
    for k, (mark, lang, code, _) in enumerate(everything):
        if mark:
            assert lang == "python", "only Python blocks are marked runnable"
            after = everything[k + 1] if k + 1 < len(everything) else None
            printed = after is not None and after[1] == "text" and after[3]
            found.append((code, after[2] if printed else None))
    return found


def test_the_page_has_runnable_blocks():
    assert len(runnable()) >= 2


@pytest.mark.parametrize("code, output", runnable(), ids=lambda v: (v or "")[:30])
def test_each_runnable_block_runs_and_prints_what_the_page_says(day, monkeypatch, code, output):
    monkeypatch.chdir(day)
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        exec(compile(code, str(DOC), "exec"), {"__name__": "lab_day"})  # noqa: S102
    assert printed.getvalue().strip()
    if output is not None:
        assert printed.getvalue() == output

"""The README's Python example of a backend, run exactly as the README prints it."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"
MOVED_MM = 5.0  # farther than the tracker's noise: the robot drove


def readme_block(marker: str) -> str:
    """The README's one ```python block that contains ``marker``."""
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    found = [block for block in blocks if marker in block]
    assert len(found) == 1, f"{len(found)} python blocks of the README contain {marker!r}"
    return found[0]


def test_the_readme_backend_example_programs_and_moves_every_robot(capsys):
    code = readme_block('open_backend("virtual"')
    names: dict = {"__name__": "readme_example"}
    exec(compile(code, str(README), "exec"), names)  # noqa: S102 - the README's own code
    upload, batches = names["upload"], names["batches"]
    assert upload.verified and upload.programmed == {uid: True for uid in range(1, 6)}
    assert str(upload.programmed) in capsys.readouterr().out
    xy = np.stack([np.column_stack([b.x_mm, b.y_mm]) for b in batches])  # (samples, robots, 2)
    start = xy[np.isfinite(xy[:, :, 0]).argmax(axis=0), np.arange(xy.shape[1])]
    moved = np.nanmax(np.hypot(*(xy - start).transpose(2, 0, 1)), axis=0)
    assert len(batches) >= 5 and (moved > MOVED_MM).all(), moved

"""Matched trials' reports served by the panel: ``/trials/<folder>/report`` is the folder's
``report.md`` as an HTML page, its figures beside it (``/trials/<folder>/figures/<png>``).

Only folders directly in the panel's trials folder are served, and only their report and
figures, as regular files that resolve inside the trials folder (``station.apps.panel.confined``):
a name with a path in it, a file that is not there or a link out of the folder is "not found".
"""

from __future__ import annotations

import html
from pathlib import Path

from station.apps.panel.confined import file_inside, folder_inside

TRIALS_URL = "/trials"
REPORT_PAGE = "report"
REPORT_FILE = "report.md"
FIGURES = "figures"
PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>body{{font-family:sans-serif;max-width:70em;margin:1em auto;padding:0 1em}}
table{{border-collapse:collapse}}td,th{{border:1px solid #bbb;padding:2px 6px}}
img{{max-width:100%}}</style></head>
<body>{body}</body></html>
"""


class NotServed(LookupError):
    """What was asked is not a matched trial's report or figure in the trials folder."""


def trial_folder(trials_out: Path, name: str) -> Path:
    """The trial folder ``name`` directly in ``trials_out``."""
    if not name or Path(name).name != name or name.startswith("."):
        raise NotServed(name)
    folder = folder_inside(trials_out, name)
    if folder is None:
        raise NotServed(name)
    return folder


def _served(trials_out: Path, path: Path) -> Path:
    """``path``, a regular file inside ``trials_out`` once its links are followed."""
    found = file_inside(trials_out, path)
    if found is None:
        raise NotServed(str(path))
    return found


def report_html(trials_out: Path, name: str) -> str:
    """The trial's ``report.md`` as a page (tables and figures as Markdown gives them)."""
    import markdown

    path = _served(trials_out, trial_folder(trials_out, name) / REPORT_FILE)
    body = markdown.markdown(path.read_text(encoding="utf-8"), extensions=["tables"])
    return PAGE.format(title=html.escape(f"matched trial {name}"), body=body)


def figure_path(trials_out: Path, name: str, file: str) -> Path:
    """One of the trial's figures (a PNG in its ``figures`` folder)."""
    if Path(file).name != file or not file.endswith(".png"):
        raise NotServed(file)
    return _served(trials_out, trial_folder(trials_out, name) / FIGURES / file)

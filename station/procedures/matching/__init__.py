"""Matched trials: a real run compared with an ensemble of simulated runs of the same trial.

``compare(real, ensemble, context)`` -> ``MatchResult``; ``write_outputs(result, out_dir)``
writes match.json, report.md, figures and match.rrd; ``summary_text(result)`` is the short
text a command prints.
"""

from station.procedures.matching.compare import MatchResult, compare
from station.procedures.matching.context import MatchContext, MatchSettings
from station.procedures.matching.errors import MatchError
from station.procedures.matching.report import MatchFiles, summary_text, write_outputs

__all__ = [
    "MatchContext",
    "MatchError",
    "MatchFiles",
    "MatchResult",
    "MatchSettings",
    "compare",
    "summary_text",
    "write_outputs",
]

"""The comparison's one entry point: a real run and its ensemble in, a ``MatchResult`` out."""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from station.procedures.matching.align import Aligned, align
from station.procedures.matching.context import MatchContext, MatchSettings
from station.procedures.matching.envelope import EnvelopeResult, compare_envelope
from station.procedures.matching.motion import RobotMotion, compare_motion
from station.procedures.matching.swarm import SwarmResult, compare_swarm
from station.procedures.matching.verdict import Verdict, judge


@dataclass(frozen=True)
class MatchResult:
    """Everything a matched trial's comparison found, with the aligned runs it came from."""

    context: MatchContext
    settings: MatchSettings
    aligned: Aligned
    envelope: EnvelopeResult
    motion: RobotMotion
    swarm: SwarmResult
    verdict: Verdict

    @property
    def headline(self) -> str:
        """ "agree" or "disagree"."""
        return self.verdict.headline


def compare(
    real: pd.DataFrame,
    ensemble: pd.DataFrame,
    context: MatchContext,
    settings: MatchSettings | None = None,
) -> MatchResult:
    """Compare a real run (one run) with an ensemble of simulated runs of the same trial."""
    settings = settings or MatchSettings()
    aligned = align(real, ensemble, context.offset_s, settings.step_s, settings.max_gap_s)
    envelope = compare_envelope(
        aligned, settings.coverage, settings.envelope_floor_mm, settings.most_divergent
    )
    motion = compare_motion(
        aligned,
        context.assumed_speeds(aligned.uid),
        context.assumed_pivots(aligned.uid),
        settings,
        context.arena_mm,
    )
    swarm = compare_swarm(aligned, context, settings)
    return MatchResult(
        context=context,
        settings=settings,
        aligned=aligned,
        envelope=envelope,
        motion=motion,
        swarm=swarm,
        verdict=judge(envelope, motion, swarm),
    )

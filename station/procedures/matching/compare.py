"""The comparison's one entry point: a real run and its ensemble in, a ``MatchResult`` out."""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from station.procedures.matching.align import Aligned, align
from station.procedures.matching.context import MatchContext, MatchSettings
from station.procedures.matching.envelope import EnvelopeResult, compare_envelope
from station.procedures.matching.motion import RobotMotion, compare_motion
from station.procedures.matching.states import StateResult, compare_states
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
    states: StateResult | None = None  # the program's states, where the real run has them

    @property
    def headline(self) -> str:
        """ "agree" or "disagree"."""
        return self.verdict.headline


def compare(
    real: pd.DataFrame,
    ensemble: pd.DataFrame,
    context: MatchContext,
    settings: MatchSettings | None = None,
    program_states: tuple[pd.DataFrame, tuple[str, ...]] | None = None,
) -> MatchResult:
    """Compare a real run (one run) with an ensemble of simulated runs of the same trial.

    ``program_states``: the real run with its ``state`` the program's (as the camera read it,
    in the ensemble's codes) and the codes' names; their shares and first times are
    compared too (``MatchResult.states``), outside the headline."""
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
    states = None
    if program_states is not None:
        table, names = program_states
        read = align(table, ensemble, context.offset_s, aligned.step_s, settings.max_gap_s)
        states = compare_states(read, names)
    return MatchResult(
        context=context,
        settings=settings,
        aligned=aligned,
        envelope=envelope,
        motion=motion,
        swarm=swarm,
        verdict=judge(envelope, motion, swarm),
        states=states,
    )

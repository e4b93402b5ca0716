"""One headline for a matched trial, "agree" or "disagree", and the numbers that decide it.

The real run disagrees with the simulation when any check fails; each check compares one
number with a named threshold, and every check is reported whether it fails or not. The
swarm's two rank tests (final positions, successes) are joined into one (``SwarmTest``), so
they cost the false alarms of one: 2 in N + 1 with N simulated runs at SWARM_ALPHA (3.9% with
50), and none can fail with fewer than 2 / SWARM_ALPHA - 1 runs. The robots' checks are
thresholds that a simulated run's robots do not reach. Measured by benchmarks/bench_match.py
(50 runs, 15 robots, 150 s of CS-CPVM, 144 trials): false alarms 13.2% before these choices
(two rank tests at 5% each and motion measured through contacts), 4.9% after.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from station.procedures.matching.envelope import EnvelopeResult
from station.procedures.matching.motion import RobotMotion
from station.procedures.matching.swarm import SwarmResult

AGREE, DISAGREE = "agree", "disagree"

SWARM_ALPHA = 0.05
"""The swarm's final positions or successes disagree when the rank test that joins them
(``swarm.SwarmTest``) has a p-value below this; the check whose own p-value is the least of
the two is the one that fails."""

SWARM_SHARE_MIN = 0.6
"""The swarm disagrees when its robots spend less than this share of the time inside their
90% envelopes (a simulated run's robots spend about 0.9 there)."""

ROBOT_SHARE_MIN = 0.1
"""A robot disagrees when it spends less than this share of the time inside its envelope
and less than every simulated copy of it does (single simulated robots go as low as about
0.15 when their ensemble splits between two ways around an obstacle)."""

MOTION_TOLERANCE = 0.25
"""A robot's motion disagrees when its measured straight speed or left or right pivot rate
differs from what the simulator assumed by more than this share (from at least
MOTION_MIN_SEGMENTS segments), or when it never drove or pivoted while its simulated copies
did."""

NAMED_AT_MOST = 5
"""A check's text names at most this many robots (match.json has them all)."""

MOTION_MIN_SEGMENTS = 2
"""Segments of free motion needed before a measured rate counts (contacts are not measured,
so two segments are the motors' own)."""

STUCK_SIM_SEGMENTS = 1
"""Segments the simulated copies must show (median per run) for a robot that never moved to
count as stuck: they could have been seen moving on the samples the camera saw."""

STUCK_SHARE = 0.25
"""A robot with no measured segment counts as stuck when it also got less than this share as
far from its start as its copies did, or less far than every simulated copy of it (a robot
too slow for a segment to be measured, at a quarter of its speed, still moves a little; one
that reached the minimum early and stopped there got as far as its copies). The second rule
needs STUCK_MIN_COPIES copies at least."""

STUCK_MIN_COPIES = 19
"""A robot exchangeable with its N simulated copies gets less far than every one of them with
probability 1 / (N + 1): from 19 copies on that is 5% at most; with fewer the rule would name
robots by chance (3 runs: one robot in four), so it is not applied."""


@dataclass(frozen=True)
class Check:
    """One number against its threshold; ``fails`` says whether it calls for "disagree"."""

    name: str
    value: float
    threshold: str
    fails: bool
    text: str


@dataclass(frozen=True)
class Verdict:
    """The headline and every check behind it."""

    headline: str
    checks: tuple[Check, ...]

    @property
    def failing(self) -> tuple[Check, ...]:
        """The checks that call for "disagree"."""
        return tuple(c for c in self.checks if c.fails)


def envelope_outliers(envelope: EnvelopeResult) -> np.ndarray:
    """The uids inside their envelope less than ROBOT_SHARE_MIN and less than every copy."""
    robots = envelope.robots
    lowest_member = np.nanmin(envelope.member_shares, axis=0)
    out = (robots.share_inside < ROBOT_SHARE_MIN) & (robots.share_inside < lowest_member)
    return robots.uid[out]


def motion_outliers(motion: RobotMotion) -> np.ndarray:
    """The uids whose measured motion is not what the simulator assumed (MOTION_TOLERANCE)."""
    off = np.zeros(len(motion.uid), dtype=bool)
    for measured in (motion.straight, motion.left, motion.right):
        off |= (measured.segments >= MOTION_MIN_SEGMENTS) & (
            np.abs(measured.error) > MOTION_TOLERANCE
        )
    stuck = (
        (motion.segments == 0)
        & (motion.sim_segments >= STUCK_SIM_SEGMENTS)
        & (
            (motion.moved_mm < STUCK_SHARE * motion.sim_moved_mm)
            | (
                (motion.moved_mm < motion.sim_least_moved_mm)
                & (motion.sim_copies >= STUCK_MIN_COPIES)
            )
        )
    )
    return motion.uid[off | stuck]


def _more(total: int) -> str:
    """What a text adds for the robots it leaves unnamed."""
    return f" and {total - NAMED_AT_MOST} more" if total > NAMED_AT_MOST else ""


def _uids(uids: np.ndarray) -> str:
    """Robots named in a text, the first NAMED_AT_MOST of them."""
    if not len(uids):
        return "none"
    return ", ".join(f"uid {int(u)}" for u in uids[:NAMED_AT_MOST]) + _more(len(uids))


def _motion_text(motion: RobotMotion, uids: np.ndarray) -> str:
    """The named robots' measured rates against the model's (those that never moved, then the
    largest errors first, at most NAMED_AT_MOST), or that a robot never moved."""
    if not len(uids):
        return "none"
    rows = np.flatnonzero(np.isin(motion.uid, uids))
    errors = np.column_stack([m.error[rows] for m in (motion.straight, motion.left, motion.right)])
    worst = np.abs(np.nan_to_num(errors)).max(axis=1)
    worst[motion.segments[rows] == 0] = np.inf
    parts = []
    for k in rows[np.argsort(-worst, kind="stable")][:NAMED_AT_MOST]:  # a few, for the text
        if motion.segments[k] == 0:
            parts.append(
                f"uid {int(motion.uid[k])} never drove or pivoted and got "
                f"{motion.moved_mm[k]:.0f} mm from its start (its copies "
                f"{motion.sim_moved_mm[k]:.0f} mm, the least {motion.sim_least_moved_mm[k]:.0f})"
            )
            continue
        rates = [
            f"{name} {m.rate[k]:.1f} {unit} (model {m.assumed[k]:.1f})"
            for name, m, unit in (
                ("drove", motion.straight, "mm/s"),
                ("pivoted left", motion.left, "deg/s"),
                ("right", motion.right, "deg/s"),
            )
            if m.segments[k]
        ]
        parts.append(f"uid {int(motion.uid[k])} " + ", ".join(rates))
    return "; ".join(parts) + _more(len(rows))


def swarm_fails(swarm: SwarmResult) -> tuple[bool, bool]:
    """Whether the final positions and the successes fail: the joint test's p-value is below
    SWARM_ALPHA, and the check's own p-value is the least of the two."""
    test = swarm.test
    joint = test.p_value < SWARM_ALPHA
    least = min(test.final_p, test.successes_p)
    return bool(joint and test.final_p <= least), bool(joint and test.successes_p <= least)


def too_few_runs(swarm: SwarmResult) -> bool:
    """Whether the ensemble is too small for the joint test to reach SWARM_ALPHA at all (its
    least p-value is 2 / (N + 1))."""
    return 2 / (len(swarm.final.test.baseline_mm) + 1) >= SWARM_ALPHA


def _successes_text(swarm: SwarmResult) -> str:
    """The successes in a line: the count and time to half success against the ensemble's,
    the curve test's p-value."""
    succ = swarm.successes
    half = succ.real.half_s[0]
    when = f"half at {half:.0f} s" if np.isfinite(half) else "half never"
    return (
        f"successes: {int(succ.real.count[0])} robots (the simulated runs' median "
        f"{np.median(succ.sim.count):g}, percentile {succ.percentile_count:.0f}), {when} "
        f"(percentile {succ.percentile_half:.0f}); success-curve p-value {succ.test.p_value:.3f}"
    )


def judge(envelope: EnvelopeResult, motion: RobotMotion, swarm: SwarmResult) -> Verdict:
    """The headline from the final-position, envelope, success and motion checks."""
    test = swarm.final.test
    share = envelope.swarm_share_inside
    strays = envelope_outliers(envelope)
    movers = motion_outliers(motion)
    final_fails, successes_fails = swarm_fails(swarm)
    joint = f"joint p = {swarm.test.p_value:.3f} (final positions and successes)"
    if too_few_runs(swarm):
        joint += f", which cannot fall below {SWARM_ALPHA:g} with so few simulated runs"
    checks = (
        Check(
            "final_positions",
            test.p_value,
            f"joint p >= {SWARM_ALPHA:g}, or this p not the least",
            final_fails,
            f"final positions: Wasserstein p-value {test.p_value:.3f} "
            f"({test.real_mm:.1f} mm from the simulated runs, which are "
            f"{np.median(test.baseline_mm):.1f} mm from each other); {joint}",
        ),
        Check(
            "swarm_envelope_share",
            share,
            f">= {SWARM_SHARE_MIN:g}",
            bool(share < SWARM_SHARE_MIN),
            f"the robots spent {100 * share:.0f}% of the time inside their "
            f"{100 * envelope.coverage:.0f}% envelopes",
        ),
        Check(
            "robot_envelope_outliers",
            float(len(strays)),
            f"no robot below {ROBOT_SHARE_MIN:g} of the time inside and below every copy",
            bool(len(strays) > 0),
            f"robots almost never inside their envelope: {_uids(strays)}",
        ),
        Check(
            "successes",
            swarm.successes.test.p_value,
            f"joint p >= {SWARM_ALPHA:g}, or this p not the least",
            successes_fails,
            f"{_successes_text(swarm)}; {joint}",
        ),
        Check(
            "robot_motion",
            float(len(movers)),
            f"speeds and pivot rates within {100 * MOTION_TOLERANCE:.0f}% of the model",
            bool(len(movers) > 0),
            f"robots moving unlike the model: {_motion_text(motion, movers)}",
        ),
    )
    headline = DISAGREE if any(c.fails for c in checks) else AGREE
    return Verdict(headline=headline, checks=checks)

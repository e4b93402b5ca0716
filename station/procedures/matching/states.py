"""The program's states, real against simulated: the share of time the swarm spent in each
and the time it first reached each, the real run's (its LEDs as the camera read them) against
the ensemble's 2.5 and 97.5 percentiles.

On the common grid (align.py), a state's share is the share of the robot-samples whose state
is known (the camera read a colour naming one, at least MIN_LED_CONFIDENCE sure) that are in
it; the swarm first reaches a state at the first grid time some robot is in it (a state
shorter than a sample is seen, or missed, alike on both sides). A state neither side reached
is no disagreement; these figures are reported, not part of the headline.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from station.procedures.matching.align import UNKNOWN_STATE, Aligned

PERCENTILES = (2.5, 97.5)


@dataclass(frozen=True)
class StateResult:
    """Per state (``names``), the real run's share and first time against the ensemble's."""

    names: tuple[str, ...]
    real_share: np.ndarray  # (states,) NaN: no state read
    real_first_s: np.ndarray  # (states,) s from RUN, inf: never reached
    sim_share: np.ndarray  # (runs, states)
    sim_first_s: np.ndarray  # (runs, states)
    share_band: np.ndarray  # (states, 2): the ensemble's 2.5 and 97.5 percentiles
    first_band: np.ndarray  # (states, 2), inf where that share of runs never reached it
    real_known_share: float  # the share of the real robot-samples whose state was read

    @property
    def share_outside(self) -> np.ndarray:
        """(states,) whether the real share lies outside the ensemble's band."""
        low, high = self.share_band.T
        return (self.real_share < low) | (self.real_share > high)

    @property
    def first_outside(self) -> np.ndarray:
        """(states,) whether the real first time lies outside the band (both never: inside)."""
        low, high = self.first_band.T
        real = self.real_first_s
        return ~((real >= low) & (real <= high)) & ~(np.isinf(real) & np.isinf(high))


def state_shares(state: np.ndarray, count: int) -> np.ndarray:
    """(runs, states): the share of known robot-samples in each state of (runs, samples,
    robots) codes; NaN for a run with no known state."""
    hot = state[..., None] == np.arange(count)
    known = (state != UNKNOWN_STATE).sum(axis=(1, 2))[:, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(known > 0, hot.sum(axis=(1, 2)) / known, np.nan)


def first_reached(state: np.ndarray, t_s: np.ndarray, count: int) -> np.ndarray:
    """(runs, states): the first grid time some robot is in each state, of (runs, samples,
    robots) codes; inf where no robot ever is."""
    seen = (state[..., None] == np.arange(count)).any(axis=2)  # (runs, samples, states)
    return np.where(seen.any(axis=1), t_s[np.argmax(seen, axis=1)], np.inf)


def band(values: np.ndarray) -> np.ndarray:
    """(states, 2): the 2.5 and 97.5 percentiles over runs (NaN runs left out; inf kept, so a
    state enough runs never reach has an infinite upper end)."""
    out = np.full((values.shape[1], 2), np.nan)
    for k in range(values.shape[1]):  # a handful of states
        column = values[:, k][~np.isnan(values[:, k])]
        if column.size:
            out[k] = np.percentile(column, PERCENTILES, method="inverted_cdf")
    return out


def compare_states(aligned: Aligned, names: tuple[str, ...]) -> StateResult:
    """The real run's states (``aligned.real.state``, codes of ``names``) against the
    ensemble's (``aligned.sim.state``, the same codes)."""
    count = len(names)
    real, sim = aligned.real.state, aligned.sim.state
    real_share = state_shares(real, count)[0]
    sim_share = state_shares(sim, count)
    real_first = first_reached(real, aligned.t_s, count)[0]
    sim_first = first_reached(sim, aligned.t_s, count)
    known = aligned.real.known
    read = (real != UNKNOWN_STATE) & known
    return StateResult(
        names=tuple(names),
        real_share=real_share,
        real_first_s=real_first,
        sim_share=sim_share,
        sim_first_s=sim_first,
        share_band=band(sim_share),
        first_band=band(sim_first),
        real_known_share=float(read.sum() / max(int(known.sum()), 1)),
    )

"""The simulator's message model of one robot, from what it heard and missed in a survey.

Per bin of true centre distance (``BIN_MM`` wide): the share of the messages sent to it that
it heard (reception probability, made non-increasing with distance by a weighted
pool-adjacent-violators pass, as reception only falls with distance) and, of those heard,
the bias and spread (sd) of its distance estimate against the camera's distance. A bin with
fewer than ``MIN_SENT`` messages gets no figure (None), never a guess.
"""

from __future__ import annotations

import numpy as np

from calibration.profiles import MessageModel

BIN_MM = 10.0
FIRST_MM = 30.0
LAST_MM = 200.0
MIN_SENT = 30
MIN_HEARD = 10


def bin_edges() -> np.ndarray:
    """The distance bins' edges, mm."""
    return np.arange(FIRST_MM, LAST_MM + BIN_MM / 2, BIN_MM)


def decreasing_fit(rate: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """The weighted least-squares non-increasing sequence nearest ``rate`` (NaN bins skipped)."""
    ok = np.isfinite(rate) & (weight > 0)
    values, weights, sizes = [], [], []
    for r, w in zip(rate[ok], weight[ok], strict=True):
        values.append(float(r))
        weights.append(float(w))
        sizes.append(1)
        while len(values) > 1 and values[-2] < values[-1]:  # pool a rise into one block
            w2, w1 = weights.pop(), weights.pop()
            v2, v1 = values.pop(), values.pop()
            s2, s1 = sizes.pop(), sizes.pop()
            values.append((v1 * w1 + v2 * w2) / (w1 + w2))
            weights.append(w1 + w2)
            sizes.append(s1 + s2)
    fitted = np.repeat(values, sizes) if values else np.zeros(0)
    out = np.full(rate.shape, np.nan)
    out[ok] = fitted
    return out


def fit_message_model(
    sent_mm: np.ndarray, heard: np.ndarray, heard_mm: np.ndarray, estimate_mm: np.ndarray
) -> MessageModel:
    """The model from every message sent to the robot (true distance (n,), heard (n,) bool)
    and, for those heard, true distances (m,) and the robot's estimates (m,)."""
    edges = bin_edges()
    centres = (edges[:-1] + edges[1:]) / 2
    sent_bin = np.digitize(sent_mm, edges) - 1
    inside = (sent_bin >= 0) & (sent_bin < centres.size)
    sent = np.bincount(sent_bin[inside], minlength=centres.size)
    got = np.bincount(sent_bin[inside], weights=heard[inside].astype(float), minlength=centres.size)
    with np.errstate(all="ignore"):
        rate = np.where(sent >= MIN_SENT, got / sent, np.nan)
    reception = decreasing_fit(rate, sent.astype(float))
    error = np.asarray(estimate_mm, float) - np.asarray(heard_mm, float)
    heard_bin = np.digitize(heard_mm, edges) - 1
    ok = (heard_bin >= 0) & (heard_bin < centres.size)
    n = np.bincount(heard_bin[ok], minlength=centres.size)
    total = np.bincount(heard_bin[ok], weights=error[ok], minlength=centres.size)
    squares = np.bincount(heard_bin[ok], weights=error[ok] ** 2, minlength=centres.size)
    with np.errstate(all="ignore"):
        bias = np.where(n >= MIN_HEARD, total / n, np.nan)
        spread = np.where(n >= MIN_HEARD, np.sqrt(np.maximum(squares / n - bias**2, 0)), np.nan)
    return MessageModel(
        distance_mm=tuple(float(c) for c in centres),
        reception=_optional(reception),
        bias_mm=_optional(bias),
        spread_mm=_optional(spread),
        samples=tuple(int(s) for s in sent),
    )


def _optional(values: np.ndarray) -> tuple[float | None, ...]:
    return tuple(None if not np.isfinite(v) else round(float(v), 4) for v in values)

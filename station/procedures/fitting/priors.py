"""The simulator's parameters ``trial fit`` infers, each with its uniform prior.

Each is a key of the trial spec's ``[sim]``: the light sensor's noise (light units), the share
of messages a robot hears, and the noise of its distance estimate (mm). The bounds are wide
for a Kilobot: a sensor's noise of a few units, most messages heard, estimates good to a few
millimetres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Parameter:
    """One fitted parameter: its ``[sim]`` key, what it is, and its uniform prior's bounds."""

    key: str
    what: str
    low: float
    high: float


PARAMETERS = (
    Parameter("light_noise_sd", "light-sensor noise (sd, light units)", 0.0, 12.0),
    Parameter("msg_success", "share of messages a robot hears", 0.3, 1.0),
    Parameter("distance_noise_mm", "distance-estimate noise (sd, mm)", 0.0, 15.0),
)


def bounds(parameters: tuple[Parameter, ...] = PARAMETERS) -> tuple[np.ndarray, np.ndarray]:
    """The priors' lower and upper bounds, (parameters,) each."""
    return np.array([p.low for p in parameters]), np.array([p.high for p in parameters])


def draw_prior(rng: np.random.Generator, count: int, parameters=PARAMETERS) -> np.ndarray:
    """``count`` draws from the priors, (count, parameters)."""
    low, high = bounds(parameters)
    return low + (high - low) * rng.random((count, len(parameters)))


def inside_prior(theta: np.ndarray, parameters=PARAMETERS) -> np.ndarray:
    """Whether each draw (..., parameters) lies in the priors' support."""
    low, high = bounds(parameters)
    return np.all((theta >= low) & (theta <= high), axis=-1)

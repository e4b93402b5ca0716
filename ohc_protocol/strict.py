"""The strict base of every configuration and file model, in the lowest package.

A key the model does not know is an error (a typo is never ignored), a model cannot be
changed once made, and a number must be finite (``nan`` and ``inf`` are refused, also where a
bound such as ``gt=0`` would let ``inf`` through). ``ohc_protocol.files.describe_problems``
turns its validation errors into the one line a user sees.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class StrictModel(BaseModel):
    """A pydantic model that forbids unknown keys, is frozen and takes only finite numbers."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

"""Errors of the Kilobot world, by phase: configuration, formation, running."""

from sim_backend.errors import SimError


class FormationError(SimError):
    """Initial poses cannot be made or are invalid (outside the walls, overlapping)."""


class WorldRunError(SimError):
    """A world cannot run as asked (wrong controller output, unsupported combination)."""


class FieldError(SimError, ValueError):
    """A light field that cannot be built or evaluated as asked (a bad map, mismatched arrays)."""

"""How much memory a study holds at its peak, from the shapes of the arrays it allocates, so
that a command can refuse, before any work, a size that would not fit."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Footprint:
    """Bytes a study holds at once: ``working`` for the chunks in flight (the largest set
    that runs at the same time) and ``kept`` for the results of every chunk, kept to the end."""

    working: int
    kept: int

    @property
    def total(self) -> int:
        """The peak: the chunks in flight while every result is kept."""
        return self.working + self.kept


def combined(footprints: list[Footprint]) -> Footprint:
    """Studies run one chunk queue after another (a sweep's points): the largest working set,
    every kept result."""
    return Footprint(
        working=max((f.working for f in footprints), default=0),
        kept=sum(f.kept for f in footprints),
    )

"""The matching package's error: bad trajectories or settings given to a comparison."""

from station.errors import StationError


class MatchError(StationError):
    """A real run or ensemble that cannot be compared (the message says which table and why)."""

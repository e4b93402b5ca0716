"""The station's root error: anything a user can cause, printed by the CLI as one line."""


class StationError(Exception):
    """A user-caused problem in the station (bad option, file, value); the message says what and where."""

"""Root error of the simulation package."""


class SimError(Exception):
    """A user-caused problem in a simulation: a bad configuration, option or file."""

"""Root error of the simulation package."""


class SimError(Exception):
    """A user-caused problem in a simulation: a bad configuration, option or file."""


class VirtualLabError(SimError):
    """The virtual lab failed: its pty could not be opened, or its service thread stopped."""


class LabOpenError(VirtualLabError):
    """The virtual OHC's pseudo-terminal could not be opened."""


class LabFailedError(VirtualLabError):
    """The virtual OHC's service thread stopped on an error while running."""

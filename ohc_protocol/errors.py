"""Root error of the OHC protocol package, with subclasses by phase."""


class OHCError(Exception):
    """Anything that went wrong talking to an overhead controller or building its packets."""

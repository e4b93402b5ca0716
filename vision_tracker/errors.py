"""Root error of the vision tracker package."""


class TrackerError(Exception):
    """Anything a user can cause in tracking: a camera that cannot open, a bad calibration or roster."""

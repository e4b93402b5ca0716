"""Root error of the calibration package."""


class CalibrationError(Exception):
    """A user-caused problem in calibration: a bad profile, table or measurement."""

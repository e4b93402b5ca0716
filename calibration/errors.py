"""Root error of the calibration package, and its kinds."""


class CalibrationError(Exception):
    """A user-caused problem in calibration: a bad profile, table or measurement."""


class MeasurementError(CalibrationError):
    """What was measured cannot give what is asked (flat data, no robot in view, ...)."""


class Interrupted(CalibrationError):
    """The user asked to stop; what was measured so far is kept in the lab folder."""

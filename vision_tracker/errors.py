"""Root error of the vision tracker package, with one subclass per phase."""


class TrackerError(Exception):
    """Anything a user can cause in tracking: a camera that cannot open, a bad calibration or roster."""


class SourceOpenError(TrackerError):
    """A frame source (camera device, stream URL, video file, image folder) cannot be opened."""


class NotMjpegError(SourceOpenError):
    """A URL answers, but not with a multipart MJPEG stream (OpenCV may still read it)."""


class SourceReadError(TrackerError):
    """A frame source failed while running (an unreadable image, a broken iterator item)."""


class ArenaCalibrationError(TrackerError):
    """An arena calibration cannot be made, or a calibration file is missing or malformed."""


class RosterError(TrackerError):
    """A roster file is missing or malformed, or maps one tag or uid twice."""


class DetectorConfigError(TrackerError):
    """The tag detector was configured with an unknown family or an impossible setting."""

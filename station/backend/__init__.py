"""The controller interface and its backends: the layer everything that drives a swarm stands on.

``interface``: the ``Backend`` base class, its types and the opener by name (``open_backend``);
``sim``: the simulated swarm (the Kilobot world of ``sim_backend``); ``real``: the OHC on a
serial port and the overhead camera (``virtual`` is the same backend on a virtual lab);
``camera``: the camera feed the real backend tracks. Import the public names from here.
"""

from station.backend.interface import (
    BACKENDS,
    COMMANDS,
    STATE_NAMES,
    Backend,
    BackendError,
    CameraView,
    Observation,
    PoseBatch,
    UploadResult,
    backend_class,
    describe_error,
    did_you_mean,
    open_backend,
)

__all__ = [
    "BACKENDS",
    "COMMANDS",
    "STATE_NAMES",
    "Backend",
    "BackendError",
    "CameraView",
    "Observation",
    "PoseBatch",
    "UploadResult",
    "backend_class",
    "describe_error",
    "did_you_mean",
    "open_backend",
]

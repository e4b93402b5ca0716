"""The controller interface and its backends: the layer everything that drives a swarm stands on.

``interface``: the ``Backend`` base class and its types; ``names``: the backends by name;
``opening``: the one way to open one (``read_swarm`` checks and reads what the user named,
``open_swarm`` opens it; ``open_backend`` opens a backend by name with its own options);
``sim``: the simulated swarm (the Kilobot world of ``sim_backend``); ``real``: the OHC on a
serial port and the overhead camera (``virtual`` is the same backend on a virtual lab);
``camera``: the camera feed the real backend tracks. Import the public names from here.

The names are loaded on first use, so a command line can read ``station.backend.names``
without loading the interface and its libraries.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

_FROM = {
    "station.backend.interface": (
        "COMMANDS",
        "STATE_NAMES",
        "Backend",
        "BackendError",
        "CameraView",
        "Observation",
        "PoseBatch",
        "UploadResult",
        "describe_error",
        "did_you_mean",
    ),
    "station.backend.names": ("BACKENDS", "BACKEND_NAMES"),
    "station.backend.opening": (
        "SimWorld",
        "SwarmRequest",
        "backend_class",
        "open_backend",
        "open_swarm",
        "read_swarm",
    ),
}
_MODULE_OF = {name: module for module, names in _FROM.items() for name in names}

__all__ = [
    "BACKENDS",
    "BACKEND_NAMES",
    "COMMANDS",
    "STATE_NAMES",
    "Backend",
    "BackendError",
    "CameraView",
    "Observation",
    "PoseBatch",
    "SimWorld",
    "SwarmRequest",
    "UploadResult",
    "backend_class",
    "describe_error",
    "did_you_mean",
    "open_backend",
    "open_swarm",
    "read_swarm",
]


def __getattr__(name: str):
    """A public name, imported from its module on first use."""
    if name not in _MODULE_OF:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_MODULE_OF[name]), name)
    globals()[name] = value
    return value


if TYPE_CHECKING:
    from station.backend.interface import (
        COMMANDS,
        STATE_NAMES,
        Backend,
        BackendError,
        CameraView,
        Observation,
        PoseBatch,
        UploadResult,
        describe_error,
        did_you_mean,
    )
    from station.backend.names import BACKEND_NAMES, BACKENDS
    from station.backend.opening import (
        SimWorld,
        SwarmRequest,
        backend_class,
        open_backend,
        open_swarm,
        read_swarm,
    )

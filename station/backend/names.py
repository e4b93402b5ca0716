"""The backends by name: the registry every opener and every ``--backend`` option reads.

Each name maps to its class as ``"module:Class"``, imported only when chosen (a missing
driver matters only to its backend). This module imports nothing, so a command line can
name the backends without loading any of them.
"""

BACKENDS: dict[str, str] = {
    "sim": "station.backend.sim:SimBackend",
    "virtual": "station.backend.real:VirtualBackend",
    "real": "station.backend.real:RealBackend",
}
BACKEND_NAMES: tuple[str, ...] = tuple(BACKENDS)  # as --backend takes them

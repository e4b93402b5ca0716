"""kilolib on the host: C robot programs built with the system compiler and run in the world.

``NativeController(source, options)`` is a Controller: one shared library (one copy per
worker thread) serves every robot of every run, each robot with its own copy of the
program's globals (see build.py), called once per run per tick from the world's compiled loop.
"""

from sim_backend.native.build import NativeBuildError, build_library
from sim_backend.native.controller import DebugLine, NativeController

__all__ = ["DebugLine", "NativeBuildError", "NativeController", "build_library"]

"""The numba options the world's compiled kernels share.

``NO_REFCOUNT`` is for the kernels of a step's loops over robots and pairs, which allocate
nothing: numba counts references to every array a function or an inlined helper receives,
with atomic operations that its pruning pass cannot remove across branches (numba issue
2350), and in the per-robot and per-pair loops those counts took a quarter of a step. Its
``_nrt`` option (numba's own switch, the one that issue measures) compiles a function
without them; numba then refuses any allocation in that function at compile time.
"""

from __future__ import annotations

NO_REFCOUNT = {"cache": True, "error_model": "numpy", "_nrt": False}


def call_with_kernel(function, *args):
    """Call a cached jitted ``function`` one of whose ``args`` is another jitted function.

    numba's on-disk cache keys such an overload by the argument's function type, which holds
    its dispatcher by weak reference; an index written by another process can hold types whose
    dispatcher has vanished here, and saving a newly compiled overload then raises
    ReferenceError after the overload was compiled and added. The call is made again: it finds
    that overload in memory (only the cache file lacks it, so another process compiles it too).
    """
    try:
        return function(*args)
    except ReferenceError:
        return function(*args)

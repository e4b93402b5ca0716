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

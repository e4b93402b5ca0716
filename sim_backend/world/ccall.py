"""Calling a compiled C robot program from the world's kernels (see interface.CRunner).

A C runner's entry points are ``void f(const void *io, int64 run, int64 tick)``; the kernels
get their addresses as integers and call them through ``call_c``, a numba intrinsic, so the
calls compile (and are cached) like any other kernel code and run without the GIL.
"""

from __future__ import annotations

import numba
from llvmlite import ir
from numba import types
from numba.extending import intrinsic


@intrinsic
def call_c(typingctx, fn, io, run, tick):
    """Call the C function at address ``fn`` with (io, run, tick), all int64."""
    sig = types.void(types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        address, io_value, run_value, tick_value = args
        i64 = ir.IntType(64)
        fnty = ir.FunctionType(ir.VoidType(), [i64, i64, i64])
        pointer = builder.inttoptr(address, fnty.as_pointer())
        builder.call(pointer, [io_value, run_value, tick_value])
        return context.get_dummy_value()

    return sig, codegen


@numba.njit(cache=True, nogil=True)
def c_step_runs(fns, io, copy_of_run, tick):
    """One tick of every run through its library copy's C entry point (0: none)."""
    for r in range(copy_of_run.size):
        fn = fns[copy_of_run[r]]
        if fn != 0:
            call_c(fn, io, r, tick)

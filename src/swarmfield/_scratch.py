"""Scratch arrays on the stack, and wide vectors, for the vectorised loops of the fused step.

LLVM vectorises a loop that reads some arrays and writes others only when it can prove they
do not overlap. Arrays allocated on the heap (``np.empty``) or handed in as arguments are
opaque pointers to it; an array on the stack (an ``alloca`` of a size fixed at compile time)
is known to be distinct from every other, so loops that gather into it or compute out of it
vectorise with no run-time overlap checks.

:func:`floats` and :func:`ints` are compiled into the function that calls them (the array
lives in that function's frame, until it returns: it must not be returned or stored).

:func:`wide_vectors`, called in a compiled function, lets LLVM vectorise that function's
loops with the widest vectors the CPU has (512 bits with AVX-512). LLVM's tuning for many
Intel CPUs prefers 256 bits everywhere ("prefer-256-bit"); numba's only way to change that is
the process-wide ``NUMBA_CPU_FEATURES``, which would change every numba function of the
process. The width does not change results: each lane computes the same operations.
"""

from __future__ import annotations

import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from swarmfield._jit import DISABLED

#: Alignment (bytes) of a scratch array: a cache line, the width of a 512-bit vector. At the
#: element's own 8 bytes, where the array started depended on the caller's stack frame, and a
#: vector load or store of a misaligned array splits over two cache lines: the per-robot
#: pass ran up to a quarter slower called from one driver than from another.
ALIGN = 64

if DISABLED:

    def floats(n):
        """A float64 scratch array of n elements (uninitialised)."""
        return np.empty(n)

    def ints(n):
        """An int64 scratch array of n elements (uninitialised)."""
        return np.empty(n, dtype=np.int64)

    def wide_vectors():
        """Vectorise the calling function's loops with the widest vectors (compiled only)."""

else:
    from llvmlite import ir
    from numba.np.arrayobj import make_array, populate_array

    def _stack(dtype, llty):
        aryty = types.Array(dtype, 1, "C")

        @intrinsic
        def stack(typingctx, n):
            """A scratch array of n (an int literal) elements on the caller's stack."""
            if not isinstance(n, types.IntegerLiteral):
                return None
            size = n.literal_value

            def codegen(context, builder, signature, args):
                data = cgutils.alloca_once(builder, llty, size=size)
                data.align = ALIGN
                ary = make_array(aryty)(context, builder)
                item = context.get_constant(types.intp, context.get_abi_sizeof(llty))
                populate_array(
                    ary,
                    data=data,
                    shape=[context.get_constant(types.intp, size)],
                    strides=[item],
                    itemsize=item,
                    meminfo=None,
                )
                return ary._getvalue()

            return aryty(n), codegen

        return stack

    floats = _stack(types.float64, ir.DoubleType())
    ints = _stack(types.int64, ir.IntType(64))

    @intrinsic
    def wide_vectors(typingctx):
        """Vectorise the calling function's loops with the widest vectors the CPU has: the
        LLVM function attribute ``"prefer-vector-width"="512"`` on the function being
        compiled (llvmlite knows only LLVM's keyword attributes, so the string attribute is
        added to its set directly; it is printed as it is)."""

        def codegen(context, builder, signature, args):
            set.add(builder.function.attributes, '"prefer-vector-width"="512"')
            return context.get_dummy_value()

        return types.void(), codegen

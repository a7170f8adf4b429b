"""Scratch arrays on the stack, for the vectorised loops of the fused step.

LLVM vectorises a loop that reads some arrays and writes others only when it can prove they
do not overlap. Arrays allocated on the heap (``np.empty``) or handed in as arguments are
opaque pointers to it; an array on the stack (an ``alloca`` of a size fixed at compile time)
is known to be distinct from every other, so loops that gather into it or compute out of it
vectorise with no run-time overlap checks.

:func:`floats` and :func:`ints` are compiled into the function that calls them (the array
lives in that function's frame, until it returns: it must not be returned or stored).
"""

from __future__ import annotations

import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from swarmfield._jit import DISABLED

if DISABLED:

    def floats(n):
        """A float64 scratch array of n elements (uninitialised)."""
        return np.empty(n)

    def ints(n):
        """An int64 scratch array of n elements (uninitialised)."""
        return np.empty(n, dtype=np.int64)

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

"""Atomic counters for the threaded step's work items, in compiled code.

The threaded driver (:mod:`swarmfield.compiled.threaded`) runs each part of a step as work
items on two or more threads. Handed out by Python, each item costs its thread a round trip
through the GIL, which on a virtual machine is a wake-up of a sleeping thread (tens of µs);
and a thread that was started late, or stalled by its host, leaves the others waiting at the
end of the part. Handed out here instead, a thread takes the next item with one atomic
fetch-and-add on a counter in a small int64 array, counts it done with another, and the
calling thread waits for the last one spinning on that count: no GIL, items of tens of µs,
and a thread that starts late takes fewer.

:func:`fetch_add` and :func:`load` are LLVM's ``atomicrmw add`` and an acquire load
(sequentially consistent): what one thread wrote before counting an item done is seen by the
thread that reads the count. With ``NUMBA_DISABLE_JIT=1`` they are plain Python (the GIL
makes them atomic).
"""

from __future__ import annotations

from numba import types
from numba.extending import intrinsic

from swarmfield._jit import DISABLED

if DISABLED:

    def fetch_add(a, i, v):
        """a[i] += v atomically; returns the old a[i] (a: int64 array)."""
        old = int(a[i])
        a[i] = old + v
        return old

    def load(a, i):
        """a[i], read atomically (acquire)."""
        return int(a[i])

else:
    from numba.core import cgutils
    from numba.np.arrayobj import make_array

    def _pointer(context, builder, aryty, ary, idx):
        array = make_array(aryty)(context, builder, ary)
        return cgutils.get_item_pointer(context, builder, aryty, array, [idx], wraparound=False)

    @intrinsic
    def fetch_add(typingctx, a, i, v):
        """a[i] += v atomically (sequentially consistent); returns the old a[i]. ``a`` is a
        C-contiguous int64 array."""
        if not (isinstance(a, types.Array) and a.dtype == types.int64 and a.ndim == 1):
            return None

        def codegen(context, builder, signature, args):
            ary, idx, val = args
            idx = context.cast(builder, idx, signature.args[1], types.intp)
            val = context.cast(builder, val, signature.args[2], types.int64)
            ptr = _pointer(context, builder, signature.args[0], ary, idx)
            return builder.atomic_rmw("add", ptr, val, "seq_cst")

        return types.int64(a, i, v), codegen

    @intrinsic
    def load(typingctx, a, i):
        """a[i], read atomically (acquire): it sees what was written before the atomic update
        that stored the value it reads. ``a`` is a C-contiguous int64 array."""
        if not (isinstance(a, types.Array) and a.dtype == types.int64 and a.ndim == 1):
            return None

        def codegen(context, builder, signature, args):
            ary, idx = args
            idx = context.cast(builder, idx, signature.args[1], types.intp)
            ptr = _pointer(context, builder, signature.args[0], ary, idx)
            return builder.load_atomic(ptr, "acquire", 8)

        return types.int64(a, i), codegen


__all__ = ["fetch_add", "load"]

r"""Non-temporal ("streaming") stores for the batched kernels (numba intrinsics; imports numba).

A large result is written once and not read back by the kernel, so sending it through the cache
costs twice: every cache line written is first read from memory (the "read for ownership") and
then evicts something useful. A non-temporal store of a whole 64-byte line skips both: the line
goes from a write-combining buffer straight to memory. When the output is large (see
``STREAM_MIN_BYTES`` in :mod:`jacserve.kinematics.fast`) the kernels compute results into a small
scratch block (in the cache) and copy it out with :func:`stream_line`, one full line per store: a
few lines at a time into an output that starts a line, else a chunk at a time, its partial first
and last lines by ordinary stores;
:func:`store_fence` then makes the streamed lines visible to every thread before the kernel
returns (non-temporal stores are weakly ordered).

Both are plain LLVM: a ``<8 x double>`` store with ``!nontemporal`` metadata (x86: ``vmovntpd``;
on other targets whatever the backend makes of the hint, at worst an ordinary store) and, on x86,
``sfence`` (elsewhere a sequentially consistent ``fence``).

numba's on-disk cache of the kernels follows :mod:`jacserve.kinematics._fastkernels` only: after
an edit of this module alone, touch that file (or clear its ``__pycache__``) so they recompile.
"""

from __future__ import annotations

import platform

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["LINE", "store_fence", "stream_line"]

#: float64 values per 64-byte cache line (what one :func:`stream_line` writes).
LINE = 8
_X86 = platform.machine().lower() in ("x86_64", "amd64", "i386", "i686", "x86")


@intrinsic
def stream_line(typingctx, dst, dst_index, src, src_index):
    """``dst[dst_index : dst_index + 8] = src[src_index : src_index + 8]``, one non-temporal store.

    ``dst`` and ``src`` are contiguous 1-D float64 arrays; the address of ``dst[dst_index]`` must be
    64-byte aligned and both ranges in bounds (neither is checked: the caller guarantees them).
    """
    sig = types.void(dst, dst_index, src, src_index)

    def codegen(context, builder, signature, args):
        dst_t, src_t = signature.args[0], signature.args[2]
        d = context.make_array(dst_t)(context, builder, args[0])
        s = context.make_array(src_t)(context, builder, args[2])
        dp = cgutils.get_item_pointer(
            context, builder, dst_t, d, [args[1]], wraparound=False, boundscheck=False
        )
        sp = cgutils.get_item_pointer(
            context, builder, src_t, s, [args[3]], wraparound=False, boundscheck=False
        )
        line = ir.VectorType(ir.DoubleType(), LINE)
        value = builder.load(builder.bitcast(sp, line.as_pointer()), align=8)
        store = builder.store(value, builder.bitcast(dp, line.as_pointer()), align=64)
        store.set_metadata("nontemporal", builder.module.add_metadata([ir.IntType(32)(1)]))
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def store_fence(typingctx):
    """Order every earlier (streamed) store before any later one: ``sfence`` on x86."""
    sig = types.void()

    def codegen(context, builder, signature, args):
        if _X86:
            fn = cgutils.get_or_insert_function(
                builder.module, ir.FunctionType(ir.VoidType(), []), "llvm.x86.sse.sfence"
            )
            builder.call(fn, [])
        else:
            builder.fence("seq_cst")
        return context.get_dummy_value()

    return sig, codegen

"""Borrowed arrays: the compiled loop's buffers without reference counting.

An array that numba receives from Python carries a *meminfo* (its reference count), and numba
increments / decrements it atomically every time the array, a slice of it or a tuple holding
it is passed to a function or taken out of a tuple. In the generated RK4 loop (dozens of
kernel calls per stage, each with a dozen array arguments) those atomic operations cost about
a third of the run. ``borrowed(value)`` returns the same arrays (same data, shape and strides)
with a null meminfo: numba then skips the counting (``NRT_incref`` of a null meminfo is a
no-op). Tuples and named tuples are rebuilt with their arrays borrowed, recursively.

Safe because the Python caller holds the original arrays for the whole call of the compiled
function, and nothing borrowed is returned to Python or kept after the call.
"""
from __future__ import annotations

from typing import Any

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


def _borrow(context: Any, builder: Any, ty: Any, value: Any) -> Any:
    if isinstance(ty, types.Array):
        src = context.make_array(ty)(context, builder, value=value)
        src.meminfo = cgutils.get_null_value(src.meminfo.type)
        src.parent = cgutils.get_null_value(src.parent.type)
        return src._getvalue()
    if isinstance(ty, types.BaseTuple):
        items = [_borrow(context, builder, t, builder.extract_value(value, i)) for i, t in enumerate(ty.types)]
        return context.make_tuple(builder, ty, items)
    if context.enable_nrt:  # anything else is returned as a new reference (a no-op for numbers)
        context.nrt.incref(builder, ty, value)
    return value


@intrinsic
def borrowed(typingctx: Any, value: Any) -> Any:
    """``value`` with every array in it borrowed (see the module docstring)."""

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return _borrow(context, builder, signature.args[0], args[0])

    return value(value), codegen

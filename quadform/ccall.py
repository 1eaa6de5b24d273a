"""Calling a C function by its address from compiled (numba) code.

``ccall(addr, (a1, a2, ...))`` calls the C function at the integer address ``addr`` with the
arguments of the tuple and returns its ``int`` result (an ``int32``: FMI status codes). The
address is a run-time value (it comes from a loaded shared library, e.g. an FMU's binary, and
changes with every process), so code that uses ``ccall`` can be cached on disk by numba.

Argument types: numba integers are passed as C integers of their width (an ``int64`` also
carries a pointer or a ``size_t``: the same register on the 64-bit platforms the project
builds for), ``float64`` as ``double``. Only usable inside numba-compiled code.
"""
from __future__ import annotations

from typing import Any

from llvmlite import ir
from numba import types
from numba.extending import intrinsic


def _ll_type(ty: Any) -> ir.Type:
    if isinstance(ty, types.Integer):
        return ir.IntType(ty.bitwidth)
    return ir.DoubleType()


@intrinsic
def ccall(typingctx: Any, addr: Any, args: Any) -> Any:
    """``int32 (*addr)(args...)`` (see the module docstring)."""
    if not isinstance(addr, types.Integer) or not isinstance(args, types.BaseTuple):
        return None
    if not all(isinstance(a, types.Integer) or a == types.float64 for a in args.types):
        return None
    arg_types = list(args.types)

    def codegen(context: Any, builder: Any, signature: Any, llargs: Any) -> Any:
        fnty = ir.FunctionType(ir.IntType(32), [_ll_type(a) for a in arg_types])
        fptr = builder.inttoptr(llargs[0], fnty.as_pointer())
        return builder.call(fptr, [builder.extract_value(llargs[1], i) for i in range(len(arg_types))])

    return types.int32(addr, args), codegen

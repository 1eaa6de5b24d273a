"""Calling a C function by its address from compiled (numba) code.

``ccall(addr, (a1, a2, ...))`` calls the C function at the integer address ``addr`` with the
arguments of the tuple and returns its ``int`` result (an ``int32``: FMI status codes). The
address is a run-time value (it comes from a loaded shared library, e.g. an FMU's binary, and
changes with every process), so code that uses ``ccall`` can be cached on disk by numba.

Argument types: numba integers are passed as C integers of their width (an ``int64`` also
carries a pointer or a ``size_t``: the same register on the 64-bit platforms the project
builds for), ``float64`` as ``double``. Only usable inside numba-compiled code.

``load_f64 / store_f64 / load_i64 / store_i64(addr[, value])`` read and write a ``double`` /
``int64_t`` at an integer address (and ``load_/store_`` ``f32``, ``i8``, ``u8``, ``i16``, ``u16``,
``i32``, ``u32``, ``u64`` the other C value types of FMI; a store converts its value to the
type as numba's cast does: float64 -> float32 rounds to nearest, integers truncate): memory shared with C (or a numpy array's buffer, by its
``ctypes.data``) used without an array object, hence without numba's reference counting.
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


def _pointer(builder: Any, addr: Any, ty: ir.Type) -> Any:
    return builder.inttoptr(addr, ty.as_pointer())


def _load(nb_type: Any, ll_type: ir.Type, name: str) -> Any:
    """An intrinsic ``name(addr)``: the value of ``ll_type`` at the integer address ``addr``."""
    def load(typingctx: Any, addr: Any) -> Any:
        if not isinstance(addr, types.Integer):
            return None

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            return builder.load(_pointer(builder, args[0], ll_type))

        return nb_type(addr), codegen

    load.__name__ = load.__qualname__ = name
    return intrinsic(load)


def _store(nb_type: Any, ll_type: ir.Type, kind: type, name: str) -> Any:
    """An intrinsic ``name(addr, value)``: write ``value`` (a numba ``kind``) as ``ll_type`` at ``addr``."""
    def store(typingctx: Any, addr: Any, value: Any) -> Any:
        if not isinstance(addr, types.Integer) or not isinstance(value, kind):
            return None

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            builder.store(context.cast(builder, args[1], value, nb_type), _pointer(builder, args[0], ll_type))
            return context.get_dummy_value()

        return types.none(addr, value), codegen

    store.__name__ = store.__qualname__ = name
    return intrinsic(store)


load_f64 = _load(types.float64, ir.DoubleType(), "load_f64")
load_i64 = _load(types.int64, ir.IntType(64), "load_i64")
store_f64 = _store(types.float64, ir.DoubleType(), types.Float, "store_f64")
store_i64 = _store(types.int64, ir.IntType(64), types.Integer, "store_i64")
load_f32 = _load(types.float32, ir.FloatType(), "load_f32")
store_f32 = _store(types.float32, ir.FloatType(), types.Float, "store_f32")
load_i8 = _load(types.int8, ir.IntType(8), "load_i8")
load_u8 = _load(types.uint8, ir.IntType(8), "load_u8")
load_i16 = _load(types.int16, ir.IntType(16), "load_i16")
load_u16 = _load(types.uint16, ir.IntType(16), "load_u16")
load_i32 = _load(types.int32, ir.IntType(32), "load_i32")
load_u32 = _load(types.uint32, ir.IntType(32), "load_u32")
load_u64 = _load(types.uint64, ir.IntType(64), "load_u64")
store_i8 = _store(types.int8, ir.IntType(8), types.Integer, "store_i8")
store_i16 = _store(types.int16, ir.IntType(16), types.Integer, "store_i16")
store_i32 = _store(types.int32, ir.IntType(32), types.Integer, "store_i32")

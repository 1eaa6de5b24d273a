"""A block's parameters pinned in memory, for the trampolines (``quadform.kernelcache``).

The compiled loop used to take every block's parameters (a tuple of named tuples of arrays,
~135 values for Section IV-A, ~230 for IV-B) as one argument and hand each trampoline its
block's element. numba unboxes such an argument field by field in the loop's entry and passes
each element flattened: that alone was about a third of the loop's compile (a function doing
nothing with IV-B's parameters compiled in 2.5 s) and made the loop's type depend on every
block's parameter types.

Here the parameters of a block whose kernels are called by address are written once per run,
from Python, in numba's own in-memory representation (its data model: ``pack``), into a buffer
the run keeps; the loop passes the buffer's address, an ``int64``, and the trampoline reads the
value back (``params_at``). The arrays in it are *borrowed* as in ``quadform.borrow``: their
meminfo is null (nothing reference-counted), their data pointer that of the frozen parameter
array the run holds for as long as the buffer.

The layout is numba's data type of the parameters (``DataModel.get_data_type``), laid out by
the platform's C rules (``_size_align``: natural alignment, what LLVM's default data layout
gives these types on the 64-bit targets numba supports; tests/engine/test_pinned.py checks the
offsets against llvmlite's own). Types other than floats, integers, booleans, arrays and
(named) tuples of them are not packed: ``packable`` is False and the block's parameters are
passed by value as before.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import types
from numba.extending import intrinsic


class NotPackable(TypeError):
    """The parameters hold a type this module does not write (see the module docstring)."""


def _data_model(ty: Any) -> Any:
    from numba.core.registry import cpu_target

    return cpu_target.target_context.data_model_manager[ty]


def _size_align(llty: Any) -> tuple[int, int]:
    """(size, alignment) in bytes of an LLVM data type (C rules, no packed structs)."""
    from llvmlite import ir

    if isinstance(llty, ir.IntType):
        for n in (1, 2, 4, 8):
            if llty.width <= 8 * n:
                return n, n
    elif isinstance(llty, ir.DoubleType):
        return 8, 8
    elif isinstance(llty, ir.FloatType):
        return 4, 4
    elif isinstance(llty, ir.PointerType):
        return 8, 8
    elif isinstance(llty, ir.ArrayType):
        size, align = _size_align(llty.element)
        return size * llty.count, align
    elif isinstance(llty, ir.LiteralStructType) and not llty.packed:
        _, size, align = _struct_layout(llty)
        return size, align
    raise NotPackable(f"no layout for the LLVM type {llty}")


def _struct_layout(llty: Any) -> tuple[list[int], int, int]:
    """The members' offsets, the size and the alignment of a (non-packed) LLVM struct type."""
    offsets, at, align = [], 0, 1
    for el in llty.elements:
        s, a = _size_align(el)
        at = -(-at // a) * a
        offsets.append(at)
        at += s
        align = max(align, a)
    return offsets, -(-at // align) * align, align


def element_offsets(llty: Any) -> list[int]:
    """Offsets of the members of an LLVM struct or array data type (for tests against llvmlite)."""
    from llvmlite import ir

    if isinstance(llty, ir.ArrayType):
        return [i * _size_align(llty.element)[0] for i in range(llty.count)]
    return _struct_layout(llty)[0]


def _writer(ty: Any, llty: Any) -> Any:
    """A function ``write(buf, offset, value)`` for numba type ``ty`` with data type ``llty``."""
    if isinstance(ty, types.Boolean):
        return lambda buf, at, v: struct.pack_into("<B", buf, at, 1 if v else 0)
    if isinstance(ty, types.Float) and ty.bitwidth in (32, 64):
        fmt = "<d" if ty.bitwidth == 64 else "<f"
        return lambda buf, at, v: struct.pack_into(fmt, buf, at, float(v))
    if isinstance(ty, types.Integer) and ty.bitwidth in (8, 16, 32, 64):
        fmt = "<" + {8: "b", 16: "h", 32: "i", 64: "q"}[ty.bitwidth]
        fmt = fmt.upper() if not ty.signed else fmt
        return lambda buf, at, v: struct.pack_into(fmt, buf, at, int(v))
    if isinstance(ty, types.Array):
        return _array_writer(ty, llty)
    if isinstance(ty, types.BaseTuple):
        models = [_data_model(t).get_data_type() for t in ty.types]
        writers = [_writer(t, m) for t, m in zip(ty.types, models)]
        offsets = element_offsets(llty)
        if len(offsets) != len(writers):
            raise NotPackable(f"{ty}: {len(writers)} members, a data type of {len(offsets)}")

        def write(buf: Any, at: int, v: Any) -> None:
            for w, o, x in zip(writers, offsets, v):
                w(buf, at + o, x)
        return write
    raise NotPackable(f"parameters of type {ty} are not packed")


def _array_writer(ty: Any, llty: Any) -> Any:
    """numba's array struct (``ArrayModel``): meminfo and parent null (borrowed), then nitems,
    itemsize, data, shape, strides -- taken by the model's member names."""
    fields = getattr(_data_model(ty), "_fields", None)
    expected = ("meminfo", "parent", "nitems", "itemsize", "data", "shape", "strides")
    if tuple(fields or ()) != expected or len(llty.elements) != len(expected):
        raise NotPackable(f"numba's array model has members {fields}, expected {expected}")
    o = dict(zip(expected, element_offsets(llty)))
    nd = ty.ndim
    shape_fmt = f"<{nd}q"

    def write(buf: Any, at: int, a: np.ndarray) -> None:
        struct.pack_into("<Q", buf, at + o["meminfo"], 0)
        struct.pack_into("<Q", buf, at + o["parent"], 0)
        struct.pack_into("<q", buf, at + o["nitems"], a.size)
        struct.pack_into("<q", buf, at + o["itemsize"], a.itemsize)
        struct.pack_into("<Q", buf, at + o["data"], a.__array_interface__["data"][0])
        if nd:
            struct.pack_into(shape_fmt, buf, at + o["shape"], *a.shape)
            struct.pack_into(shape_fmt, buf, at + o["strides"], *a.strides)
    return write


_plans: dict[Any, tuple[int, Any] | None] = {}


def _plan(ty: Any) -> tuple[int, Any] | None:
    """(size, writer) of parameters of numba type ``ty``, or None if they are not packed."""
    if ty not in _plans:
        try:
            llty = _data_model(ty).get_data_type()
            _plans[ty] = (_size_align(llty)[0], _writer(ty, llty))
        except NotPackable:
            _plans[ty] = None
    return _plans[ty]


def packable(ty: Any) -> bool:
    """Whether parameters of numba type ``ty`` can be pinned (see the module docstring)."""
    return _plan(ty) is not None


@dataclass(frozen=True)
class Pinned:
    """A block's parameters in numba's representation at ``address``; holds what it points to."""

    value: Any  # the frozen parameters: the arrays the buffer's pointers borrow
    buffer: np.ndarray

    @property
    def address(self) -> int:
        return int(self.buffer.ctypes.data)


def pack(value: Any, ty: Any) -> Pinned:
    """``value`` (of numba type ``ty``, arrays C-contiguous) written in numba's representation."""
    plan = _plan(ty)
    if plan is None:
        raise NotPackable(f"parameters of type {ty} are not packed")
    size, write = plan
    buf = np.zeros(max(1, -(-size // 8)), dtype=np.int64)  # 8-byte aligned
    write(memoryview(buf).cast("B"), 0, value)
    return Pinned(value, buf)


@intrinsic
def params_at(typingctx: Any, addr: Any, tyref: Any) -> Any:
    """The value of type ``tyref`` (a numba type, as a global) held at the integer ``addr``
    (written by ``pack``; its arrays borrowed, nothing counted)."""
    if not isinstance(addr, types.Integer) or not isinstance(tyref, types.TypeRef):
        return None
    ty = tyref.instance_type

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        dm = context.data_model_manager[ty]
        ptr = builder.inttoptr(args[0], dm.get_data_type().as_pointer())
        return dm.load_from_data_pointer(builder, ptr)

    return ty(addr, tyref), codegen

"""A block's parameters pinned in memory, for the trampolines (``quadform.kernelcache``).

The compiled loop used to take every block's parameters (a tuple of named tuples of arrays,
~135 values for Section IV-A, ~230 for IV-B) as one argument and hand each trampoline its
block's element. numba unboxes such an argument field by field in the loop's entry and passes
each element flattened: that alone was about a third of the loop's compile (a function doing
nothing with IV-B's parameters compiled in 2.5 s) and made the loop's type depend on every
block's parameter types.

Here the parameters of a block whose kernels are called by address are written once per run,
from Python, in numba's own in-memory representation, into a buffer the run keeps. ``recipe``
derives from numba's data model the steps that write a value of the type;
``quadform.paramtypes.pack`` follows them, and ``quadform.paramtypes`` keeps them so that a later
process writes the parameters without numba (``quadform.runimage``). The loop passes the
buffer's address, an ``int64``, and the trampoline reads the value back (``params_at``). The
arrays in it are *borrowed* as in ``quadform.borrow``: their meminfo is null (nothing
reference-counted), their data pointer that of the frozen parameter array the run holds for as
long as the buffer.

The layout is numba's data type of the parameters (``DataModel.get_data_type``), laid out by
the platform's C rules (``_size_align``: natural alignment, what LLVM's default data layout
gives these types on the 64-bit targets numba supports; tests/engine/test_pinned.py checks the
offsets against llvmlite's own). Types other than floats, integers, booleans, arrays and
(named) tuples of them are not packed: ``packable`` is False and the block's parameters are
passed by value as before.
"""
from __future__ import annotations

from typing import Any

from numba import types
from numba.extending import intrinsic

from . import paramtypes
from .paramtypes import NotPackable, Pinned

__all__ = ["NotPackable", "Pinned", "element_offsets", "pack", "packable", "params_at", "recipe"]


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


def _recipe(ty: Any, llty: Any, at: int, path: tuple, out: list) -> None:
    """Append to ``out`` the steps (``quadform.paramtypes.pack``) writing a value of numba type
    ``ty`` with data type ``llty`` at byte ``at``; ``path``: its indices in the parameters."""
    if isinstance(ty, types.Boolean):
        out.append(("b1", at, path, None))
    elif isinstance(ty, types.Float) and ty.bitwidth in (32, 64):
        out.append((f"f{ty.bitwidth // 8}", at, path, None))
    elif isinstance(ty, types.Integer) and ty.bitwidth in (8, 16, 32, 64):
        out.append((f"{'i' if ty.signed else 'u'}{ty.bitwidth // 8}", at, path, None))
    elif isinstance(ty, types.Array):
        # numba's array struct (ArrayModel): meminfo and parent null (borrowed), then nitems,
        # itemsize, data, shape, strides -- taken by the model's member names
        fields = getattr(_data_model(ty), "_fields", None)
        expected = ("meminfo", "parent", "nitems", "itemsize", "data", "shape", "strides")
        if tuple(fields or ()) != expected or len(llty.elements) != len(expected):
            raise NotPackable(f"numba's array model has members {fields}, expected {expected}")
        out.append(("array", at, path, tuple(element_offsets(llty))))
    elif isinstance(ty, types.BaseTuple):
        models = [_data_model(t).get_data_type() for t in ty.types]
        offsets = element_offsets(llty)
        if len(offsets) != len(models):
            raise NotPackable(f"{ty}: {len(models)} members, a data type of {len(offsets)}")
        for i, (t, m, o) in enumerate(zip(ty.types, models, offsets)):
            _recipe(t, m, at + o, (*path, i), out)
    else:
        raise NotPackable(f"parameters of type {ty} are not packed")


_recipes: dict[Any, tuple[int, tuple | None]] = {}


def recipe(ty: Any) -> tuple[int, tuple | None]:
    """(size in bytes, the steps writing a value) of parameters of numba type ``ty``, or (0, None)
    if they are not packed (``quadform.paramtypes.ParamType``)."""
    if ty not in _recipes:
        try:
            llty = _data_model(ty).get_data_type()
            steps: list = []
            _recipe(ty, llty, 0, (), steps)
            _recipes[ty] = (_size_align(llty)[0], tuple(steps))
        except NotPackable:
            _recipes[ty] = (0, None)
    return _recipes[ty]


def packable(ty: Any) -> bool:
    """Whether parameters of numba type ``ty`` can be pinned (see the module docstring)."""
    return recipe(ty)[1] is not None


def pack(value: Any, ty: Any) -> Pinned:
    """``value`` (of numba type ``ty``, arrays C-contiguous) written in numba's representation."""
    size, steps = recipe(ty)
    if steps is None:
        raise NotPackable(f"parameters of type {ty} are not packed")
    return paramtypes.pack(value, paramtypes.ParamType(str(ty), size, steps))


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

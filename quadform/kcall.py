"""Calling a numba-compiled kernel by its address from compiled code (``quadform.compiled``).

``kcall(addr, tag, layout, P, a1, a2, ...)`` calls the function at the integer address ``addr`` --
a kernel compiled on its own by ``quadform.kernelcache`` -- in numba's own calling convention
(the one numba uses between two jitted functions: a pointer for the ``int64`` result, one for
exception info, then the arguments flattened), and returns its ``int64`` result. An exception
the kernel raises propagates as from any jitted call.

Because the callee is not part of the caller's LLVM module, the caller's compile does not type,
lower or optimise the kernel again: the generated loop of a diagram compiles in a fraction of
the time, and the kernel's machine code is compiled once per (function, argument types) and
cached on disk independently of the diagram.

``layout`` (a string constant) says how the trailing arguments make the kernel's arguments, one
letter per kernel argument:

* ``f`` -- a float (one argument);
* ``i`` -- an integer, passed as an ``int64`` (one argument);
* ``a`` -- an array (one argument, passed as it is);
* ``v`` -- a view ``buf[start:stop]`` of a 1-d float buffer (three arguments: ``buf, start,
  stop``), built in the call without reference counting (a null meminfo, as
  ``quadform.borrow``), the same data, shape and stride as numba's slice;
* ``p`` -- an element of the tuple ``P`` (one argument: its constant index). ``P`` itself is a
  plain argument of the call: not packed with the others, nothing counted or copied for it.
  The generated loop uses it only for parameters ``quadform.pinned`` does not write; the others
  go as ``i``, the address of the block's pinned parameters, which its trampoline reads back.

Views and parameters made in the call are not variables of the caller: numba has nothing to
count or release for them (a generated loop with ~150 views as variables spent most of its
compile on that).

The caller and the callee must agree on the argument types exactly (the flattened layout
follows from them). ``tag`` -- a string constant, ``type_tag`` of the types the kernel was
compiled for -- is checked against the types the call makes when the caller is compiled: a
mismatch is a typing error naming both, never a call with the wrong layout.
"""
from __future__ import annotations

from typing import Any, Sequence

from numba import types
from numba.core import cgutils
from numba.core.errors import TypingError
from numba.extending import intrinsic

from .kernelcache import type_tag

#: the type of a view (``v``) and of the 1-d float buffers it is taken from
VIEW = types.Array(types.float64, 1, "C")
_WIDTH = {"f": 1, "i": 1, "a": 1, "v": 3, "p": 1}


def _kernel_types(layout: str, tup: Any, args: Sequence[Any]) -> tuple[Any, ...]:
    """The kernel's argument types the call makes of ``args`` (TypingError if they do not fit)."""
    if sum(_WIDTH.get(c, 0) for c in layout) != len(args) or not set(layout) <= set(_WIDTH):
        raise TypingError(f"kcall: layout {layout!r} does not fit {len(args)} arguments")
    out, i = [], 0
    for c in layout:
        a = args[i]
        if c == "f":
            if a != types.float64:
                raise TypingError(f"kcall: argument {i} should be a float64, got {a}")
            out.append(a)
        elif c == "i":
            if not isinstance(a, types.Integer):
                raise TypingError(f"kcall: argument {i} should be an integer, got {a}")
            out.append(types.int64)
        elif c == "a":
            out.append(a)
        elif c == "v":
            if not (isinstance(a, types.Array) and a.dtype == types.float64 and a.ndim == 1 and a.layout == "C"
                    and all(isinstance(b, types.Integer) for b in args[i + 1:i + 3])):
                raise TypingError(f"kcall: a view needs a 1-d C float64 buffer and two integers, got {args[i:i + 3]}")
            out.append(VIEW)
        else:
            if not isinstance(tup, types.BaseTuple) or not isinstance(a, types.IntegerLiteral):
                raise TypingError(f"kcall: a parameter needs P to be a tuple and a constant index, got {tup}, {a}")
            out.append(tup.types[a.literal_value])
        i += _WIDTH[c]
    return tuple(out)


@intrinsic(prefer_literal=True)
def kcall(typingctx: Any, addr: Any, tag: Any, layout: Any, tup: Any, *args: Any) -> Any:
    """``int64 kernel(...)`` at ``addr`` in numba's calling convention (see the module docstring)."""
    if not (isinstance(addr, types.Integer) and isinstance(tag, types.StringLiteral)
            and isinstance(layout, types.StringLiteral)):
        return None
    code = layout.literal_value
    argtys = _kernel_types(code, tup, args)
    if type_tag(argtys) != tag.literal_value:
        raise TypingError(f"kcall: the call makes {argtys} (tag {type_tag(argtys)}), "
                          f"the kernel was compiled for tag {tag.literal_value}")
    star = tuple(args)

    def codegen(context: Any, builder: Any, signature: Any, llargs: Any) -> Any:
        from numba.np.arrayobj import populate_array  # numba's array support: only to compile

        packed = llargs[4]
        vals, i = [], 0
        for c in code:
            a = builder.extract_value(packed, i)
            if c == "v":
                buf = context.make_array(star[i])(context, builder, value=a)
                start = context.cast(builder, builder.extract_value(packed, i + 1), star[i + 1], types.intp)
                stop = context.cast(builder, builder.extract_value(packed, i + 2), star[i + 2], types.intp)
                view = context.make_array(VIEW)(context, builder)
                populate_array(view, data=builder.gep(buf.data, [start]), shape=[builder.sub(stop, start)],
                               strides=[buf.itemsize], itemsize=buf.itemsize, meminfo=None)
                a = view._getvalue()
            elif c == "p":
                a = builder.extract_value(llargs[3], star[i].literal_value)
            elif c == "i":
                a = context.cast(builder, a, star[i], types.int64)
            vals.append(a)
            i += _WIDTH[c]
        fnty = context.call_conv.get_function_type(types.int64, argtys)
        fptr = builder.inttoptr(llargs[0], fnty.as_pointer())
        status, res = context.call_conv.call_function(builder, fptr, types.int64, argtys, vals)
        with cgutils.if_unlikely(builder, status.is_error):
            context.call_conv.return_status_propagate(builder, status)
        return res

    return types.int64(addr, tag, layout, tup, types.StarArgTuple.from_types(star)), codegen


@intrinsic
def view_at(typingctx: Any, addr: Any, n: Any) -> Any:
    """The 1-d float64 array of ``n`` elements at the integer address ``addr`` (C layout, no
    reference counting: the memory belongs to a buffer the caller holds)."""
    if not isinstance(addr, types.Integer) or not isinstance(n, types.Integer):
        return None

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        from numba.np.arrayobj import populate_array

        a, k = (context.cast(builder, v, t, types.intp) for v, t in zip(args, signature.args))
        out = context.make_array(VIEW)(context, builder)
        data = builder.inttoptr(a, context.get_value_type(types.float64).as_pointer())
        itemsize = context.get_constant(types.intp, 8)
        populate_array(out, data=data, shape=[k], strides=[itemsize], itemsize=itemsize, meminfo=None)
        return out._getvalue()

    return VIEW(addr, n), codegen

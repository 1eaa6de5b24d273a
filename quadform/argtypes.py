"""numba's type of the compiled loop's arguments, known without numba's ``typeof`` each time.

A run passes its loop ~30 arguments, among them the blocks' parameters (a tuple of
namedtuples of arrays); numba's dispatcher types every one at every call, through
``typeof``'s single dispatch and the hashing of each tuple's member types (~2 ms a run with
the kernels' own parameter types in ``compiled.Plan``), and its array rule imports
``numpy.ma`` (~7 ms of a fresh process) to refuse masked arrays. ``typeof`` here gives the same
type (tests/engine/test_compiled.py checks it against ``numba.typeof``) from a key of the value's
structure -- kind, dtype, dimensions, layout, write flag -- looked up in a memo; a value of
another kind goes to ``numba.typeof``.
"""
from __future__ import annotations

from typing import Any

import numpy as np

_memo: dict[Any, Any] = {}


def typeof(v: Any) -> Any:
    """``numba.typeof(v)`` (purpose: argument)."""
    key = _key(v)
    if key is None:
        import numba

        return numba.typeof(v)
    ty = _memo.get(key)
    if ty is None:
        ty = _memo[key] = _type(v)
    return ty


def _key(v: Any) -> Any:
    t = type(v)
    if t is float or t is bool:
        return t
    if t is int:  # numba's rule (typeof._typeof_int): by the bits of v, or of -v - 1 if v < 0
        bits = (v if v >= 0 else -v - 1).bit_length()
        return (t, "intp") if bits < 32 else (t, "int64") if bits < 64 else (t, "uint64") if v >= 0 and bits == 64 else None
    if t is np.ndarray:
        if v.dtype.kind not in "fiub" or not v.dtype.isnative:
            return None
        f = v.flags
        return (t, v.dtype.str, v.ndim, f.c_contiguous, f.f_contiguous, f.writeable)
    if isinstance(v, tuple) and (t is tuple or hasattr(v, "_fields")):
        keys = tuple(_key(x) for x in v)
        return None if any(k is None for k in keys) else (t, keys)
    return None


def _type(v: Any) -> Any:
    from numba.core import types
    from numba.np import numpy_support

    if isinstance(v, np.ndarray):  # as numba.core.typing.typeof._typeof_ndarray (v is no masked array)
        return types.Array(numpy_support.from_dtype(v.dtype), v.ndim, numpy_support.map_layout(v), readonly=not v.flags.writeable)
    if isinstance(v, tuple):  # as _typeof_tuple
        return types.BaseTuple.from_types([typeof(x) for x in v], type(v))
    import numba

    return numba.typeof(v)

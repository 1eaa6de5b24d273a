"""What the compiled loop needs of a block's parameter type, known without importing numba.

``quadform.compiled.Plan`` names each block's parameter type in the generated loop (the type tag
of its trampoline call, ``quadform.kernelcache.type_tag``) and, where ``quadform.pinned`` writes
that type, pins the parameters (``pack``: numba's in-memory representation, laid out by numba's
data model). Both come from numba's type of the parameters. Here they are kept, per structure of
the parameter value (``quadform.argtypes``' key: kinds, dtypes, dimensions, named-tuple
classes), in a memo the run saves in ``$QUADFORM_CACHE`` (``paramtypes_<numba version>.pkl``; a wheel
ships one beside its precompiled code), so that a later process plans the same diagram without
numba (``quadform.runimage``). A value whose
structure the memo does not hold is typed by numba (and then remembered).

A ``ParamType`` holds the type's name (numba's ``str`` of it: what the tag hashes), whether it is
pinned, and the *recipe* that writes a value of it: a list of (kind, offset, path, extra) -- a
float, an integer or a boolean at a byte offset, or an array's struct (meminfo and parent null,
nitems, itemsize, data, shape, strides at their offsets) -- made by ``quadform.pinned.recipe``
from numba's data model; ``pack`` follows it.
"""
from __future__ import annotations

import hashlib
import pickle
import struct
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import argtypes, versions
from .kernelcache import shipped_roots, write_atomic

#: bump when the recipe's meaning changes (it names the memo file)
RECIPE_VERSION = 1

_lock = threading.Lock()
_memo: dict[str, ParamType] = {}
_state = {"read": False, "dirty": False}


class NotPackable(TypeError):
    """The parameters hold a type ``quadform.pinned`` does not write."""


@dataclass(frozen=True)
class ParamType:
    """A block's parameter type as the loop sees it (module docstring)."""

    name: str  # numba's str of the type
    size: int = 0  # bytes of the pinned value (0: not pinned)
    recipe: tuple | None = None  # how a value is written (None: passed by value)
    numba_type: Any = field(default=None, compare=False, repr=False)  # set when numba typed it here

    @property
    def packable(self) -> bool:
        return self.recipe is not None

    def __str__(self) -> str:  # what kernelcache.type_tag hashes: numba's str of the type
        return self.name


@dataclass(frozen=True)
class Pinned:
    """A block's parameters in numba's representation at ``address``; holds what it points to."""

    value: Any  # the frozen parameters: the arrays the buffer's pointers borrow
    buffer: np.ndarray

    @property
    def address(self) -> int:
        return int(self.buffer.ctypes.data)


def _structure(v: Any) -> str | None:
    """A string of ``v``'s structure (what its numba type depends on), or None if ``argtypes``
    does not know the kind."""
    key = argtypes._key(v)
    return None if key is None else _spell(key)


def _spell(key: Any) -> str:
    if isinstance(key, type):
        fields = getattr(key, "_fields", None)
        return f"{key.__module__}.{key.__qualname__}{list(fields) if fields is not None else ''}"
    if isinstance(key, tuple):
        return "(" + ",".join(_spell(k) for k in key) + ")"
    return repr(key)


def of(value: Any) -> ParamType:
    """The parameter type of ``value`` (frozen parameters): from the memo, else typed by numba."""
    skey = _structure(value)
    if skey is not None:
        _read()
        got = _memo.get(skey)
        if got is not None:
            return got
    from . import pinned  # numba

    ty = argtypes.typeof(value)
    size, recipe = pinned.recipe(ty)
    got = ParamType(str(ty), size, recipe, ty)
    if skey is not None:
        with _lock:
            _memo[skey] = ParamType(got.name, size, recipe)
            _state["dirty"] = True
    return got


def known(value: Any) -> bool:
    """Whether ``of(value)`` needs no numba."""
    skey = _structure(value)
    if skey is None:
        return False
    _read()
    return skey in _memo


def _path() -> Path:
    from .compiled import cache_dir

    tag = hashlib.sha256(f"{versions.numba()}|{RECIPE_VERSION}".encode()).hexdigest()[:16]
    return cache_dir() / f"paramtypes_{tag}.pkl"


def _read() -> None:
    if _state["read"]:
        return
    with _lock:
        if _state["read"]:
            return
        _state["read"] = True
        path = _path()  # this cache's memo, then those shipped beside precompiled code (quadform.precompile)
        for p in [path, *(root / path.name for root, _ in shipped_roots())]:
            try:
                got = pickle.loads(p.read_bytes())
                if isinstance(got, dict):
                    for k, v in got.items():
                        if isinstance(k, str) and isinstance(v, tuple) and len(v) == 3:
                            _memo.setdefault(k, ParamType(*v))
            except (OSError, pickle.UnpicklingError, EOFError, ValueError, TypeError, AttributeError):
                pass  # no memo (or a damaged one): numba types the parameters


def save() -> None:
    """Write the memo if it learnt a type (atomically; a cache that cannot be written is skipped)."""
    if not _state["dirty"]:
        return
    with _lock:
        _state["dirty"] = False
        data = pickle.dumps({k: (v.name, v.size, v.recipe) for k, v in _memo.items()}, protocol=pickle.HIGHEST_PROTOCOL)
        try:
            write_atomic(_path(), data)
        except OSError:
            pass


def _at(value: Any, path: tuple) -> Any:
    for i in path:
        value = value[i]
    return value


_FORMATS = {"f8": "<d", "f4": "<f", "b1": "<B", "i1": "<b", "i2": "<h", "i4": "<i", "i8": "<q",
            "u1": "<B", "u2": "<H", "u4": "<I", "u8": "<Q"}


def pack(value: Any, ptype: ParamType) -> Pinned:
    """``value`` (of type ``ptype``, arrays C-contiguous) written in numba's representation."""
    if ptype.recipe is None:
        raise NotPackable(f"parameters of type {ptype.name} are not packed")
    buf = np.zeros(max(1, -(-ptype.size // 8)), dtype=np.int64)  # 8-byte aligned
    mem = memoryview(buf).cast("B")
    for kind, at, path, extra in ptype.recipe:
        v = _at(value, path)
        if kind == "array":  # extra: the offsets of meminfo, parent, nitems, itemsize, data, shape, strides
            meminfo, parent, nitems, itemsize, data, shape, strides = extra
            struct.pack_into("<Q", mem, at + meminfo, 0)
            struct.pack_into("<Q", mem, at + parent, 0)
            struct.pack_into("<q", mem, at + nitems, v.size)
            struct.pack_into("<q", mem, at + itemsize, v.itemsize)
            struct.pack_into("<Q", mem, at + data, v.__array_interface__["data"][0])
            if v.ndim:
                struct.pack_into(f"<{v.ndim}q", mem, at + shape, *v.shape)
                struct.pack_into(f"<{v.ndim}q", mem, at + strides, *v.strides)
        elif kind == "b1":
            struct.pack_into("<B", mem, at, 1 if v else 0)
        elif kind[0] == "f":
            struct.pack_into(_FORMATS[kind], mem, at, float(v))
        else:
            struct.pack_into(_FORMATS[kind], mem, at, int(v))
    return Pinned(value, buf)

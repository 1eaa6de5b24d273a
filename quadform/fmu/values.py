"""FMI value types at the boundary of the float64 signal buffer.

Which FMI types can be ports and of which value kind (``quadform.ports``): Real/Float64/Float32
are ``real``; Integer, Int8...UInt64 ``integer``; Boolean ``boolean``; Enumeration
``enumeration`` (its declared type's name as ``enum``). String (and FMI 3 Binary/Clock) values
are not signals: Strings are set as parameters and String outputs are read into the run's
metadata (``FmuBlock``). A port's values are grouped per FMI setter/getter (``group_of``) so that
each evaluation makes one call per type group.

Exactness: an integer travels as a float64, which holds every integer up to 2^53 in magnitude.
Inputs must be whole numbers within their type's range, and within +-2^53 for Int64/UInt64;
Int64/UInt64 outputs beyond 2^53 are an error, never a silently rounded value. Parameters
(``coerce``) are set from Python values directly, so the full Int64/UInt64 range is available
there.
"""
from __future__ import annotations

from math import prod
from typing import Any

import numpy as np

from ..errors import show
from . import kernel as K

REALS = ("Real", "Float64", "Float32")
INTS = ("Integer", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64")
#: FMI type -> (group: the name in fmiXSet<group>/Get<group>, C value type K.T_*)
_GROUPS = {
    2: {"Real": ("Real", K.T_F64), "Integer": ("Integer", K.T_I32), "Enumeration": ("Integer", K.T_I32),
        "Boolean": ("Boolean", K.T_B32)},
    3: {"Float64": ("Float64", K.T_F64), "Float32": ("Float32", K.T_F32), "Int8": ("Int8", K.T_I8),
        "UInt8": ("UInt8", K.T_U8), "Int16": ("Int16", K.T_I16), "UInt16": ("UInt16", K.T_U16),
        "Int32": ("Int32", K.T_I32), "UInt32": ("UInt32", K.T_U32), "Int64": ("Int64", K.T_I64),
        "UInt64": ("UInt64", K.T_U64), "Enumeration": ("Int64", K.T_I64), "Boolean": ("Boolean", K.T_B8)},
}
_RANGE = {K.T_I8: (-2**7, 2**7 - 1), K.T_U8: (0, 2**8 - 1), K.T_I16: (-2**15, 2**15 - 1), K.T_U16: (0, 2**16 - 1),
          K.T_I32: (-2**31, 2**31 - 1), K.T_U32: (0, 2**32 - 1), K.T_I64: (-2**53, 2**53), K.T_U64: (0, 2**53),
          K.T_B32: (0, 1), K.T_B8: (0, 1)}
_INT_RANGE = {"Int8": (-2**7, 2**7 - 1), "UInt8": (0, 2**8 - 1), "Int16": (-2**15, 2**15 - 1), "UInt16": (0, 2**16 - 1),
              "Int32": (-2**31, 2**31 - 1), "Integer": (-2**31, 2**31 - 1), "UInt32": (0, 2**32 - 1),
              "Int64": (-2**63, 2**63 - 1), "UInt64": (0, 2**64 - 1)}
#: fmpy setter method of each FMI type (parameters, before initialisation)
SETTERS = {
    2: {"Real": "setReal", "Integer": "setInteger", "Enumeration": "setInteger", "Boolean": "setBoolean", "String": "setString"},
    3: {"Float64": "setFloat64", "Float32": "setFloat32", "Int8": "setInt8", "UInt8": "setUInt8", "Int16": "setInt16",
        "UInt16": "setUInt16", "Int32": "setInt32", "UInt32": "setUInt32", "Int64": "setInt64", "UInt64": "setUInt64",
        "Enumeration": "setInt64", "Boolean": "setBoolean", "String": "setString"},
}


def port_kind(v: Any) -> str | None:
    """The value kind of a port carrying variable ``v``, or None if it cannot be a port."""
    if v.type in REALS:
        return "real"
    if v.type in INTS:
        return "integer"
    return {"Boolean": "boolean", "Enumeration": "enumeration"}.get(v.type)


def enum_name(v: Any) -> str:
    return getattr(v.declaredType, "name", "") or "" if v.type == "Enumeration" else ""


def enum_items(v: Any) -> dict[str, int]:
    """Item name -> value of an enumeration variable's type."""
    items = getattr(v.declaredType, "items", None) or []
    return {it.name: int(it.value) for it in items}


def group_of(fmi: int, v: Any) -> tuple[str, int]:
    """(group name, K.T_* code) of the setter/getter for variable ``v``."""
    return _GROUPS[fmi][v.type]


def limits(fmi: int, v: Any) -> tuple[float, float]:
    """[lo, hi] that an input value of ``v`` must lie in (whole numbers for non-real types)."""
    code = group_of(fmi, v)[1]
    if code in (K.T_F64, K.T_F32):
        return -np.inf, np.inf
    if v.type == "Enumeration":
        vals = list(enum_items(v).values())
        if vals:
            return float(min(vals)), float(max(vals))
    lo, hi = _RANGE[code]
    return float(lo), float(hi)


def shape_of(v: Any, values: dict[str, Any], by_vr: dict[int, Any]) -> tuple[int, ...]:
    """The array shape of ``v`` (``()`` for a scalar): each ``<Dimension>``'s ``start``, or the
    value of the structural parameter it names (``values``: what ``parameters`` sets, else its start)."""
    out = []
    for d in v.dimensions:
        if d.start is not None:
            out.append(int(d.start))
            continue
        sp = d.variable if getattr(d, "variable", None) is not None else by_vr.get(d.valueReference)
        if sp is None:
            raise ValueError(f"variable {v.name!r}: a dimension refers to value reference {d.valueReference}, which no variable has")
        val = values.get(sp.name, sp.start)
        out.append(int(val if not isinstance(val, str) else val.split()[0]))
    return tuple(out)


def coerce(v: Any, value: Any, shape: tuple[int, ...], where: str) -> list[Any]:
    """A parameter value for ``v`` (of ``shape``) as the flat list of Python values its setter
    takes; ValueError (one line, ``where``) if the type, the shape or an enumeration item is wrong."""
    t = v.type
    arr = value
    if shape:
        a = np.array(value, dtype=object)
        if a.shape != shape:
            got = "a scalar" if a.ndim == 0 else f"shape {list(a.shape)}"
            raise ValueError(f"{where}: expects an array of shape {list(shape)} (nested lists), got {got}: {show(value)}")
        arr = list(a.reshape(-1))
    items = arr if shape else [value]
    return [_scalar(v, t, x, where) for x in items]


def _scalar(v: Any, t: str, x: Any, where: str) -> Any:
    is_int = isinstance(x, (int, np.integer)) and not isinstance(x, (bool, np.bool_))
    if t in REALS and (is_int or isinstance(x, (float, np.floating))):
        return float(x)
    if t in INTS:
        if isinstance(x, float) and x.is_integer() and abs(x) <= 2.0**53:
            x, is_int = int(x), True
        if is_int:
            lo, hi = _INT_RANGE[t]
            if not lo <= int(x) <= hi:
                raise ValueError(f"{where}: {int(x)} is out of the range of {t} [{lo}, {hi}]")
            return int(x)
    elif t == "Enumeration":
        items = enum_items(v)
        listing = ", ".join(f"{k}={n}" for k, n in items.items())
        if isinstance(x, str):
            if x in items:
                return items[x]
            raise ValueError(f"{where}: {x!r} is not an item of enumeration {enum_name(v) or '?'} ({listing})")
        if is_int:
            if items and int(x) not in items.values():
                raise ValueError(f"{where}: {int(x)} is not the value of an item of enumeration {enum_name(v) or '?'} ({listing})")
            return int(x)
    elif t == "Boolean" and isinstance(x, (bool, np.bool_)):
        return bool(x)
    elif t == "String" and isinstance(x, str):
        return x
    expected = {"Enumeration": "an item name or its integer value", "Boolean": "true or false",
                "String": "a string"}.get(t, "a number" if t in REALS else "an integer")
    raise ValueError(f"{where}: expects {expected} (type {t}), got {show(x)}")


def settable_reason(v: Any) -> str | None:
    """Why ``v`` cannot be set before initialisation (None: it can): inputs, parameters and
    variables with ``initial`` exact or approx can (FMI 2 4.2.4 / FMI 3 2.4.7, table of initial)."""
    if v.variability == "constant":
        return "it is a constant"
    if v.causality in ("independent",):
        return "it is the independent variable"
    if v.causality == "calculatedParameter":
        return "it is a calculatedParameter (the FMU computes it)"
    if v.causality in ("input", "parameter", "structuralParameter"):
        return None
    initial = v.initial
    if initial in ("exact", "approx"):
        return None
    return f"its initial is {initial or 'calculated'!r} (only variables with initial exact or approx have settable start values)"


def size(shape: tuple[int, ...]) -> int:
    return prod(shape)


def to_c(code: int, vals: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray | None, int]:
    """The float64 ``vals`` as the C buffer's values (the Python path of ``kernel._set_inputs``);
    (None, j) if entry j does not fit."""
    if code >= K.T_I8:
        ok = (vals >= lo) & (vals <= hi) & (vals == np.floor(vals))
        if not ok.all():
            return None, int(np.argmin(ok))
    return vals.astype(K.T_DTYPES[code]), -1


def from_c(code: int, buf: np.ndarray) -> tuple[np.ndarray | None, int]:
    """The C buffer as float64 (the Python path of ``kernel._get_outputs``); (None, j) if entry j
    is an Int64/UInt64 beyond 2^53."""
    if code in (K.T_B32, K.T_B8):
        return (buf != 0).astype(np.float64), -1
    if code in (K.T_I64, K.T_U64):
        bad = (buf > 2**53) | ((buf < -(2**53)) if code == K.T_I64 else False)
        if np.any(bad):
            return None, int(np.argmax(bad))
    return buf.astype(np.float64), -1

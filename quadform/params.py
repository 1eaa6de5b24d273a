"""Typed block parameters with defaults and validation.

A block class lists ``Param`` objects; ``resolve_params`` turns user values (from Python or
YAML) into a namedtuple ``p`` that the block's pure functions receive. Values are coerced to
``float``/``int``/``bool``/``str`` or to float numpy arrays of the declared shape.
"""
from __future__ import annotations

import functools
import math
from collections import namedtuple
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from .errors import ParamError, show

_KINDS = ("float", "int", "bool", "str", "vector", "matrix", "any")


@dataclass(frozen=True)
class Param:
    """Declaration of one parameter.

    kind: float | int | bool | str | vector | matrix | any.  ``shape`` fixes the size of a
    vector ``(n,)`` or matrix ``(n, m)``; a vector parameter given a scalar is broadcast only if
    ``broadcast`` is true (e.g. a diagonal gain ``k1 = 3`` meaning ``[3, 3, 3]``).
    """

    name: str
    kind: str
    default: Any = None
    doc: str = ""
    unit: str = ""
    shape: tuple[int, ...] | None = None
    choices: tuple[Any, ...] | None = None
    low: float | None = None  # inclusive bound
    high: float | None = None
    positive: bool = False
    broadcast: bool = False
    required: bool = False
    check: Callable[[Any], str | None] | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in _KINDS:
            raise ValueError(f"Param {self.name}: unknown kind {self.kind!r}")

    def expected(self) -> str:
        if self.kind == "vector":
            what = f"a list of {self.shape[0]} numbers" if self.shape else "a list of numbers"
            if self.broadcast:
                what += " (or one number for all entries)"
        elif self.kind == "matrix":
            what = f"a {self.shape[0]}x{self.shape[1]} list of lists" if self.shape else "a matrix"
        elif self.kind == "float":
            what = "a number"
        elif self.kind == "int":
            what = "an integer"
        elif self.kind == "bool":
            what = "true or false"
        elif self.kind == "str":
            what = "a string"
        else:
            what = "a value"
        if self.choices:
            what = "one of " + ", ".join(repr(c) for c in self.choices)
        if self.positive:
            what += " > 0"
        if self.low is not None:
            what += f" >= {self.low}"
        if self.high is not None:
            what += f" <= {self.high}"
        return what

    def coerce(self, value: Any, where: str) -> Any:
        """Return ``value`` converted to this parameter's type, or raise ParamError."""
        def bad() -> ParamError:  # built only when raised: a value's repr costs more than the checks
            return ParamError(f"{where}: parameter {self.name!r} expects {self.expected()}, got {show(value)}")

        if self.kind == "any":
            return value
        if self.kind == "bool":
            if not isinstance(value, (bool, np.bool_)):
                raise bad()
            return bool(value)
        if self.kind == "str":
            if not isinstance(value, str):
                raise bad()
            out: Any = value
        elif self.kind == "int":
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise bad()
            out = int(value)
        elif self.kind == "float":
            if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
                raise bad()
            out = float(value)
            if not math.isfinite(out):
                raise bad()
        else:  # vector / matrix
            out = self._coerce_array(value, bad)
        if self.choices is not None and out not in self.choices:
            raise bad()
        bounded = self.positive or self.low is not None or self.high is not None
        for v in np.atleast_1d(out) if bounded and self.kind in ("float", "int", "vector", "matrix") else ():
            if (self.positive and not v > 0) or (self.low is not None and v < self.low) or (
                self.high is not None and v > self.high
            ):
                raise bad()
        if self.check is not None:
            problem = self.check(out)
            if problem:
                raise ParamError(f"{where}: parameter {self.name!r}: {problem}")
        return out

    def _coerce_array(self, value: Any, bad: Callable[[], ParamError]) -> np.ndarray:
        def is_num(x: Any) -> bool:
            return not isinstance(x, bool) and isinstance(x, (int, float, np.number))

        if self.kind == "vector" and self.broadcast and is_num(value) and self.shape:
            value = [value] * self.shape[0]
        if isinstance(value, np.ndarray):
            arr = value.astype(float)
        elif type(value) is list and self.kind == "vector" and all(type(x) is float for x in value):
            arr = np.array(value, dtype=float)  # a list of Python floats (a sweep's draw): numbers, one dimension
        else:
            if not isinstance(value, (list, tuple)):
                raise bad()
            flat = value if self.kind == "vector" else [x for row in value for x in (row if isinstance(row, (list, tuple)) else [row])]
            if not all(is_num(x) for x in flat):
                raise bad()
            try:
                arr = np.array(value, dtype=float)
            except (ValueError, TypeError):
                raise bad() from None
        ndim = 1 if self.kind == "vector" else 2
        if arr.ndim != ndim or (self.shape is not None and arr.shape != tuple(self.shape)):
            raise bad()
        if not np.isfinite(arr).all():
            raise bad()
        arr.setflags(write=False)
        return arr

    def coerced_default(self, where: str) -> Any:
        """``coerce(default)``, computed once per declaration (the values are immutable: numbers,
        strings, read-only arrays; an ``any`` default is passed as it is, as ``coerce`` does)."""
        try:
            return self.__dict__["_coerced_default"]
        except KeyError:
            out = self.coerce(self.default, where)
            object.__setattr__(self, "_coerced_default", out)
            return out


def params_type(block_type: str, specs: Sequence[Param]) -> type:
    """The namedtuple class holding one block type's resolved parameters (one class per type and
    field list: building it costs ~0.7 ms, paid once rather than for every block instance)."""
    return _params_type(block_type, tuple(s.name for s in specs))


@functools.lru_cache(maxsize=None)
def _params_type(block_type: str, names: tuple[str, ...]) -> type:
    return namedtuple(f"{block_type}_params", names)  # type: ignore[misc]


def resolve_params(specs: Sequence[Param], values: dict[str, Any], where: str, ptype: type) -> Any:
    """Merge ``values`` over the defaults, validating each; unknown names are errors."""
    by_name = {s.name: s for s in specs}
    unknown = [k for k in values if k not in by_name]
    if unknown:
        known = ", ".join(by_name) or "(none)"
        raise ParamError(f"{where}: unknown parameter {unknown[0]!r}; known parameters: {known}")
    out = {}
    for s in specs:
        if s.name in values:
            out[s.name] = s.coerce(values[s.name], where)
        elif s.required:
            raise ParamError(f"{where}: parameter {s.name!r} is required ({s.expected()})")
        else:
            out[s.name] = s.coerced_default(where) if s.default is not None else None
    return ptype(**out)

"""Typed ports: a name, a shape (scalar, fixed vector or matrix), an SI unit string, a description
and a value kind.

Every signal is float64 in the engine's buffer; ``kind`` says what the values mean: ``real``
(the default), ``integer`` (whole numbers, exact up to 2^53), ``boolean`` (0.0 false, 1.0 true)
or ``enumeration`` (the item's integer value; ``enum`` names the enumeration type, e.g. an FMU's
``Mode``). Wiring checks kinds (``check_compatible``): an integer or boolean output driving a
real input (or the reverse) is an error that suggests a ``convert`` block, whose rounding is
explicit (``quadform.stdblocks.Convert``). A matrix port (shape ``(r, c)``) occupies r*c
entries of the buffer, row-major; a kernel sees it as a 1-d array of r*c entries, a block's
Python methods receive it shaped ``(r, c)`` and return it flat (r*c values, row-major).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from math import prod

from .errors import PortError

_DIMENSIONLESS = {"", "1", "-", "none"}
#: the value kinds of a port (see the module docstring)
KINDS = ("real", "integer", "boolean", "enumeration")
#: an input of this kind accepts any kind (the input of a ``convert`` block)
ANY = "any"
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def canonical_unit(unit: str) -> str:
    """Normalise a unit string so that ``N*m``, ``N.m`` and ``N m`` compare equal.

    Units are compared as strings after normalisation; quadform does not convert units
    (a connection between ``m`` and ``km`` is an error, not a silent scaling).
    """
    u = unit.strip()
    if u.lower() in _DIMENSIONLESS:
        return "1"
    u = re.sub(r"\s*[.·]\s*|\s+", "*", u)
    u = u.replace("**", "^")
    return u


@dataclass(frozen=True)
class Port:
    """One input or output of a block.

    ``shape`` is ``()`` for a scalar, ``(n,)`` for a vector of n entries or ``(r, c)`` for a
    matrix; ``kind`` one of ``KINDS`` (``enum``: the enumeration type's name, if any).
    """

    name: str
    shape: tuple[int, ...]
    unit: str
    description: str = ""
    kind: str = "real"
    enum: str = ""

    def __post_init__(self) -> None:
        if not _IDENTIFIER.fullmatch(self.name):
            raise PortError(f"port name {self.name!r} is not an identifier")
        if len(self.shape) > 2 or any(n < 1 for n in self.shape):
            raise PortError(f"port {self.name!r}: shape must be (), (n,) or (r, c), got {self.shape}")
        if self.kind not in KINDS and self.kind != ANY:
            raise PortError(f"port {self.name!r}: kind must be one of {', '.join(KINDS)}, got {self.kind!r}")

    @property
    def size(self) -> int:
        return prod(self.shape)

    def kind_text(self) -> str:
        """``real``, ``integer``, ``boolean``, ``enumeration Mode``."""
        return f"{self.kind} {self.enum}" if self.kind == "enumeration" and self.enum else self.kind

    def describe(self) -> str:
        shape = ("scalar" if self.shape == () else f"vector[{self.shape[0]}]" if len(self.shape) == 1
                 else f"matrix[{self.shape[0]}x{self.shape[1]}]")
        kind = "" if self.kind == "real" else f" {self.kind_text()}"
        return f"{shape}{kind} in {self.unit or '1'}"


def check_compatible(src: Port, src_path: str, dst: Port, dst_path: str) -> None:
    """Raise PortError naming both ends if shape, unit or kind differ."""
    if dst.kind != ANY and (src.kind != dst.kind or (src.enum and dst.enum and src.enum != dst.enum)):
        to = dst.kind + (f", enum: {dst.enum}" if dst.enum else "")
        raise PortError(
            f"kind mismatch: {src_path} is {src.kind_text()} but {dst_path} expects {dst.kind_text()}; "
            f"convert explicitly with a block {{type: convert, params: {{to: {to}}}}} between them"
        )
    if src.shape != dst.shape:
        raise PortError(
            f"shape mismatch: {src_path} is {src.describe()} but {dst_path} expects {dst.describe()}"
        )
    if canonical_unit(src.unit) != canonical_unit(dst.unit):
        raise PortError(
            f"unit mismatch: {src_path} is in {src.unit or '1'!r} but {dst_path} expects "
            f"{dst.unit or '1'!r}"
        )

"""Typed ports: a name, a shape (scalar or fixed vector), an SI unit string and a description."""
from __future__ import annotations

import re
from dataclasses import dataclass

from .errors import PortError

_DIMENSIONLESS = {"", "1", "-", "none"}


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

    ``shape`` is ``()`` for a scalar or ``(n,)`` for a vector of n entries.
    """

    name: str
    shape: tuple[int, ...]
    unit: str
    description: str = ""

    def __post_init__(self) -> None:
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", self.name):
            raise PortError(f"port name {self.name!r} is not an identifier")
        if self.shape != () and (len(self.shape) != 1 or self.shape[0] < 1):
            raise PortError(f"port {self.name!r}: shape must be () or (n,), got {self.shape}")

    @property
    def size(self) -> int:
        return 1 if self.shape == () else self.shape[0]

    def describe(self) -> str:
        shape = "scalar" if self.shape == () else f"vector[{self.shape[0]}]"
        return f"{shape} in {self.unit or '1'}"


def check_compatible(src: Port, src_path: str, dst: Port, dst_path: str) -> None:
    """Raise PortError naming both ends if shape or unit differ."""
    if src.shape != dst.shape:
        raise PortError(
            f"shape mismatch: {src_path} is {src.describe()} but {dst_path} expects {dst.describe()}"
        )
    if canonical_unit(src.unit) != canonical_unit(dst.unit):
        raise PortError(
            f"unit mismatch: {src_path} is in {src.unit or '1'!r} but {dst_path} expects "
            f"{dst.unit or '1'!r}"
        )

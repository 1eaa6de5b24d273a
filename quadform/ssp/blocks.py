"""``ssp_linear`` (a built-in type, ``quadform.ssp.blocks:Linear``): y = factor * u + offset, entry by entry.

The block an SSP connection with a ``LinearTransformation`` or a unit conversion becomes on
import (and that export writes back as the connection's transformation). Its input and output
units are declared separately (``unit_in``, ``unit_out``): the SSP connectors' units."""
from __future__ import annotations

import numpy as np

from quadform import Block, Param
from quadform.errors import ParamError, show
from quadform.kernel import Kernel, jitable

#: the type name scenarios use for this block
TYPE = "ssp_linear"


@jitable
def linear_scalar(t, x, u, P, y):
    """Kernel of a scalar ``Linear``: y = factor * u + offset. P = (factor[1], offset[1])."""
    y[0] = P[0][0] * u + P[1][0]
    return 0


@jitable
def linear_array(t, x, u, P, y):
    """Kernel of a vector ``Linear``, entry by entry."""
    f, o = P[0], P[1]
    for i in range(f.shape[0]):
        y[i] = f[i] * u[i] + o[i]
    return 0


class Linear(Block):
    """y = factor * u + offset (an SSP connection's linear transformation / unit conversion)."""

    type_name = "ssp_linear"
    summary = "y = factor u + offset, entry by entry (an SSP connection transformation)"
    params = (
        Param("factor", "any", 1.0, "a number, or one per entry of a vector port"),
        Param("offset", "any", 0.0, "a number, or one per entry of a vector port"),
        Param("size", "int", 0, "0 for a scalar port, n for vectors", unit="1", low=0),
        Param("unit_in", "str", "1", "unit of u"),
        Param("unit_out", "str", "1", "unit of y"),
    )

    def setup(self, p) -> None:
        n = max(p.size, 1)
        vals = []
        for key in ("factor", "offset"):
            raw = getattr(p, key)
            try:
                if isinstance(raw, (bool, str, dict)):
                    raise ValueError
                arr = np.array(raw, dtype=float).reshape(-1)
                arr = np.full(n, arr[0]) if arr.size == 1 else arr
                if arr.size != n or not np.all(np.isfinite(arr)):
                    raise ValueError
            except (ValueError, TypeError, IndexError):
                raise ParamError(f"block {self.name!r} (ssp_linear): parameter {key!r} expects a finite number"
                                 f"{f' or a list of {n}' if p.size else ''}, got {show(raw)}") from None
            vals.append(arr)
        self._P = (vals[0], vals[1])
        self.add_input("u", p.size, p.unit_in, "source value")
        self.add_output("y", p.size, p.unit_out, "factor u + offset", depends=("u",))

    def output(self, t, x, u, p):
        y = np.empty(self._P[0].size)
        if self.inputs[0].shape == ():
            linear_scalar(t, x, float(u[0]), self._P, y)
            return (y[0],)
        linear_array(t, x, np.asarray(u[0], dtype=float), self._P, y)
        return (y,)

    def kernel(self) -> Kernel:
        return Kernel(self._P, output=linear_scalar if self.inputs[0].shape == () else linear_array)

"""The engine's domain-free standard blocks: constant, gain, signed sum, linear state space and
the explicit value-kind conversion ``convert`` (registered as built-in block types in
``quadform.blocktypes``)."""
from __future__ import annotations

import numpy as np

from quadform import Block, Param
from quadform.errors import ParamError, SimulationError
from quadform.kernel import Kernel, jitable
from quadform.ports import KINDS

from .errors import show


@jitable
def constant_output(t, x, P, y):
    """Kernel of ``Constant``: y = value. P = (value as a 1-d array,)."""
    value = P[0]
    for i in range(value.shape[0]):
        y[i] = value[i]
    return 0


def _as_value(value, shape_name: str, where: str):
    arr = np.array(value, dtype=float)
    if arr.ndim > 1:
        raise ParamError(f"{where}: parameter {shape_name!r} must be a number or a list of numbers")
    return arr


class Constant(Block):
    """y = value (scalar, vector or matrix), with a declared unit and value kind."""

    type_name = "constant"
    summary = "constant source"
    params = (
        Param("value", "any", 0.0, "a number (scalar port), a list of numbers (vector port) or of lists (matrix)", unit="{unit}", required=True),
        Param("unit", "str", "1", "unit of the output"),
        Param("kind", "str", "real", "value kind of the output (quadform.ports): integer/enumeration need whole numbers, "
              "boolean true/false or 0/1", choices=KINDS),
        Param("enum", "str", "", "enumeration type name (kind enumeration), e.g. an FMU's 'Mode'"),
    )

    def setup(self, p) -> None:
        v = p.value
        try:
            arr = np.array(v, dtype=object)
        except ValueError:  # ragged lists
            arr = np.array([None], dtype=object)
        vals = list(arr.reshape(-1))
        boolean = p.kind == "boolean"
        ok = bool(vals) and arr.ndim <= 2 and all(isinstance(x, (int, float)) and (boolean or not isinstance(x, bool)) for x in vals)
        if not ok:
            raise ParamError(f"block {self.name!r} (constant): parameter 'value' expects a number or a non-empty list of numbers "
                             f"(or a list of equal-length lists: a matrix), got {show(v)}")
        self._y = np.array(v, dtype=float)
        if p.kind in ("integer", "enumeration") and not np.all((self._y == np.round(self._y)) & (np.abs(self._y) <= 2.0**53)):
            raise ParamError(f"block {self.name!r} (constant): kind {p.kind} needs whole numbers (|v| <= 2^53), got {show(v)}")
        if boolean and not np.all((self._y == 0) | (self._y == 1)):
            raise ParamError(f"block {self.name!r} (constant): kind boolean needs true/false or 0/1, got {show(v)}")
        self.add_output("y", self._y.shape, p.unit, "the constant value", depends=(),
                        kind=p.kind, enum=p.enum)

    def output(self, t, x, u, p):
        return (self._y if self._y.ndim < 2 else self._y.reshape(-1),)  # a matrix flat (row-major), as ports asks

    def kernel(self) -> Kernel:
        return Kernel((self._y.astype(float).reshape(-1),), output=constant_output)


CONVERT_TO = ("real", "integer", "boolean", "enumeration")
ROUNDING = ("nearest", "floor", "ceil", "trunc")
_EXACT = 2.0 ** 53  # the largest range in which float64 holds every integer


@jitable
def convert_value(v, to, rnd):
    """(status, y): ``v`` converted as ``Convert`` documents; status 1 if it cannot be."""
    if to == 0:
        return 0, v
    if to == 2:
        if v != v:
            return 1, 0.0
        return 0, 1.0 if v != 0.0 else 0.0
    if not (v - v == 0.0):  # nan or inf
        return 1, 0.0
    if rnd == 0:
        r = np.rint(v)
    elif rnd == 1:
        r = np.floor(v)
    elif rnd == 2:
        r = np.ceil(v)
    else:
        r = np.trunc(v)
    if r > _EXACT or r < -_EXACT:
        return 1, 0.0
    return 0, r + 0.0  # -0.0 -> 0.0


@jitable
def convert_scalar(t, x, u, P, y):
    """Kernel of a scalar ``Convert``. P = (to, rounding, size): indices into CONVERT_TO, ROUNDING."""
    st, r = convert_value(u, P[0], P[1])
    y[0] = r
    return st


@jitable
def convert_array(t, x, u, P, y):
    """Kernel of a vector or matrix ``Convert`` (entry by entry; u flat)."""
    for i in range(P[2]):
        st, r = convert_value(u[i], P[0], P[1])
        if st != 0:
            return st
        y[i] = r
    return 0


class Convert(Block):
    """y = u converted to another value kind, with explicit semantics (``quadform.ports``).

    ``to: real`` passes the value on unchanged (an integer, boolean or enumeration signal used as a
    number); ``to: integer`` / ``enumeration`` rounds by ``rounding`` — ``nearest`` (ties to even,
    IEEE 754 rint: 2.5 -> 2, 3.5 -> 4), ``floor``, ``ceil`` or ``trunc`` (toward zero) — and fails
    on a value that is not finite or beyond 2^53 (where float64 no longer holds every integer);
    ``to: boolean`` gives 1 for any nonzero value, 0 for zero (NaN fails). The input accepts any
    kind; the unit is unchanged (``unit``). Whether an enumeration value is one of the type's
    items is checked by the receiving block (an FMU checks its own).
    """

    type_name = "convert"
    summary = "explicit conversion between value kinds (real, integer, boolean, enumeration)"
    params = (
        Param("to", "str", None, "kind of the output: real, integer, boolean or enumeration", choices=CONVERT_TO, required=True),
        Param("rounding", "str", "nearest", "to integer/enumeration: nearest (ties to even), floor, ceil or trunc", choices=ROUNDING),
        Param("size", "any", 0, "0 for scalars, n for vectors, [r, c] for matrices"),
        Param("unit", "str", "1", "unit of input and output"),
        Param("enum", "str", "", "enumeration type name of the output (to: enumeration)"),
    )

    def setup(self, p) -> None:
        size = p.size
        ok = (isinstance(size, int) and not isinstance(size, bool) and size >= 0) or (
            isinstance(size, (list, tuple)) and len(size) in (1, 2) and all(isinstance(n, int) and n > 0 for n in size))
        if not ok:
            raise ParamError(f"block {self.name!r} (convert): parameter 'size' expects 0, n or [r, c], got {show(size)}")
        shape = size if isinstance(size, int) else tuple(size)
        self.add_input("u", shape, p.unit, "the value to convert", kind="any")
        y = self.add_output("y", shape, p.unit, f"u as {p.to}", depends=("u",), kind=p.to, enum=p.enum)
        self._P = (CONVERT_TO.index(p.to), ROUNDING.index(p.rounding), y.size)

    def output(self, t, x, u, p):
        v = np.asarray(u[0], dtype=float).reshape(-1)
        y = np.empty(v.size)
        for i in range(v.size):
            st, y[i] = convert_value(float(v[i]), self._P[0], self._P[1])
            if st:
                why = " (not finite or beyond 2^53)" if p.to != "boolean" else ""
                raise SimulationError(f"block {self.name!r} (convert): cannot convert {float(v[i])!r} to {p.to}{why}", t)
        return (y[0] if self.outputs[0].shape == () else y,)

    def kernel(self) -> Kernel:
        return Kernel(self._P, output=convert_scalar if self.outputs[0].shape == () else convert_array)


class Gain(Block):
    """y = k u, with k a scalar or a square matrix; unit of u and of y declared."""

    type_name = "gain"
    summary = "static gain y = k u"
    params = (
        Param("k", "any", 1.0, "scalar or n x n matrix"),
        Param("size", "int", 0, "0 for a scalar port, n for vectors", unit="1", low=0),
        Param("unit_in", "str", "1", "unit of u"),
        Param("unit_out", "str", "1", "unit of y"),
    )

    def setup(self, p) -> None:
        k = np.array(p.k, dtype=float) if not isinstance(p.k, (str, bool, dict)) else None
        n = p.size
        if k is None or not (k.ndim == 0 or (k.ndim == 2 and k.shape == (n, n) and n > 0)):
            raise ParamError(f"block {self.name!r} (gain): parameter 'k' expects a number or a {n}x{n} matrix, got {show(p.k)}")
        self._k = k
        self.add_input("u", n, p.unit_in, "input")
        self.add_output("y", n, p.unit_out, "k u")

    def output(self, t, x, u, p):
        return (self._k @ u[0] if self._k.ndim == 2 else self._k * u[0],)


class Sum(Block):
    """y = sum of s_i u_i with signs from a string such as ``"+-"``."""

    type_name = "sum"
    summary = "signed sum"
    params = (
        Param("signs", "str", "++", "one '+' or '-' per input", check=lambda s: None if s and set(s) <= {"+", "-"} else "use only '+' and '-'"),
        Param("size", "int", 0, "0 for scalars, n for vectors", unit="1", low=0),
        Param("unit", "str", "1", "unit of inputs and output"),
    )

    def setup(self, p) -> None:
        self._signs = np.array([1.0 if c == "+" else -1.0 for c in p.signs])
        for i in range(len(p.signs)):
            self.add_input(f"u{i + 1}", p.size, p.unit, f"term {i + 1} ({p.signs[i]})")
        self.add_output("y", p.size, p.unit, "signed sum")

    def output(self, t, x, u, p):
        y = self._signs[0] * u[0]
        for s, v in zip(self._signs[1:], u[1:]):
            y = y + s * v
        return (y,)


class StateSpace(Block):
    """Linear time-invariant system x' = A x + B u, y = C x + D u (python-control's ``ss``)."""

    type_name = "state_space"
    summary = "linear state-space system"
    params = (
        Param("A", "matrix", [[0.0]], "n x n state matrix (entry i, j in [x_i] / ([x_j] s))", unit="mixed"),
        Param("B", "matrix", [[0.0]], "n x m input matrix (entry i, j in [x_i] / ([u_j] s))", unit="mixed"),
        Param("C", "matrix", [[1.0]], "p x n output matrix (entry i, j in [y_i] / [x_j])", unit="mixed"),
        Param("D", "matrix", None, "p x m feedthrough (default zeros; entry i, j in [y_i] / [u_j])", unit="mixed"),
        Param("x0", "vector", None, "initial state (default zeros; entry i in [x_i])", unit="mixed"),
        Param("unit_in", "str", "1", "unit of u"),
        Param("unit_out", "str", "1", "unit of y"),
    )

    def setup(self, p) -> None:
        A, B, C = p.A, p.B, p.C
        n, m, q = A.shape[0], B.shape[1], C.shape[0]
        D = p.D if p.D is not None else np.zeros((q, m))
        where = f"block {self.name!r} (state_space)"
        if A.shape != (n, n) or B.shape[0] != n or C.shape[1] != n or D.shape != (q, m):
            raise ParamError(f"{where}: inconsistent shapes A {A.shape}, B {B.shape}, C {C.shape}, D {D.shape}")
        x0 = p.x0 if p.x0 is not None else np.zeros(n)
        if x0.shape != (n,):
            raise ParamError(f"{where}: parameter 'x0' expects {n} numbers, got {x0.size}")
        self._D = D
        self.add_input("u", m, p.unit_in, "input")
        self.add_output("y", q, p.unit_out, "output", depends=("u",) if np.any(D) else ())
        self.declare_state(x0)

    def output(self, t, x, u, p):
        return (p.C @ x + self._D @ u[0],)

    def derivatives(self, t, x, u, p):
        return p.A @ x + p.B @ u[0]

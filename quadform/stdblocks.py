"""The engine's domain-free standard blocks: constant, gain, signed sum, linear state space
(registered as built-in block types in ``quadform.blocktypes``)."""
from __future__ import annotations

import numpy as np

from quadform import Block, Param
from quadform.errors import ParamError
from quadform.kernel import Kernel, jitable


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
    """y = value (scalar or vector), with a declared unit."""

    type_name = "constant"
    summary = "constant source"
    params = (
        Param("value", "any", 0.0, "a number (scalar port) or a list of numbers (vector port)", unit="{unit}", required=True),
        Param("unit", "str", "1", "unit of the output"),
    )

    def setup(self, p) -> None:
        v = p.value
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) or (
            isinstance(v, (list, tuple)) and v and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v))
        if not ok:
            raise ParamError(f"block {self.name!r} (constant): parameter 'value' expects a number or a non-empty list of numbers, got {v!r}")
        self._y = np.array(v, dtype=float)
        self.add_output("y", self._y.shape[0] if self._y.ndim else (), p.unit, "the constant value", depends=())

    def output(self, t, x, u, p):
        return (self._y,)

    def kernel(self) -> Kernel:
        return Kernel((np.atleast_1d(self._y).astype(float),), output=constant_output)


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
            raise ParamError(f"block {self.name!r} (gain): parameter 'k' expects a number or a {n}x{n} matrix, got {p.k!r}")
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

"""The ``lti`` block: a python-control system (``ss``, ``tf``, ``nlsys``) or YAML matrices as a block.

The system is ``system: "package.module:attr"`` (a ``StateSpace`` or ``TransferFunction``,
converted with ``control.ss``; a discrete one, ``dt > 0``, runs as a discrete block with sample
time ``dt``; a ``NonlinearIOSystem`` runs its ``updfcn``/``outfcn(t, x, u, params)`` in Python)
or matrices ``A, B, C, D`` (``dt`` for discrete time), or ``num``/``den`` of a SISO transfer
function. With offsets (a linearization's operating point)::

    x' = A x + B (u - u0)   (x[k+1] = ... when discrete),   y = C x + D (u - u0) + y0

so a state feedback u = -K (x - x_trim) + u_trim is ``D = -K, u0 = x_trim, y0 = u_trim``.
Ports: one input ``u`` (m,) in ``unit_in`` and one output ``y`` (p,) in ``unit_out``, or named
ports splitting u and y, ``inputs: {p: [3, m], v: [3, m/s]}`` (size 0: a scalar port), in order.
With its single ports ``u``/``y`` a linear system has a kernel (the compiled path; the Python
methods run the same loops); with named ports, or a NonlinearIOSystem, it runs in Python, called
back from the compiled loop like any block without a kernel. Nothing given: y = u, one entry.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from .block import Block
from .errors import ParamError, show
from .kernel import Kernel, jitable
from .params import Param
from .plugins import PluginError, import_target


@jitable
def lti_affine(M, v, N, w, w0, c, out):
    """out = M v + N (w - w0) + c, entry by entry (the same bits in Python and numba)."""
    for i in range(out.shape[0]):
        s = c[i]
        for j in range(v.shape[0]):
            s += M[i, j] * v[j]
        for j in range(w.shape[0]):
            s += N[i, j] * (w[j] - w0[j])
        out[i] = s
    return 0


@jitable
def lti_output(t, x, u, P, y):
    """Kernel of ``LTI`` (single ports): y = C x + D (u - u0) + y0. P = (A, B, C, D, u0, y0, zeros)."""
    return lti_affine(P[2], x, P[3], u, P[4], P[5], y)


@jitable
def lti_derivatives(t, x, u, P, dx):
    """dx/dt = A x + B (u - u0)."""
    return lti_affine(P[0], x, P[1], u, P[4], P[6], dx)


@jitable
def lti_update(t, x, u, P, x_next):
    """x[k+1] = A x + B (u - u0)."""
    return lti_affine(P[0], x, P[1], u, P[4], P[6], x_next)


def _ports(spec: Any, default: str, n: int, unit: str, where: str, what: str) -> list[tuple[str, int, str]]:
    """[(name, size, unit)] of the ``inputs``/``outputs`` parameter, their sizes summing to n."""
    if spec is None:
        return [(default, n, unit)]
    if not isinstance(spec, dict) or not spec:
        raise ParamError(f"{where}: parameter {what!r} expects a mapping name: [size, unit], got {show(spec)}")
    out = []
    for name, v in spec.items():
        ok = (isinstance(v, (list, tuple)) and len(v) == 2 and isinstance(v[0], int) and not isinstance(v[0], bool)
              and v[0] >= 0 and isinstance(v[1], str))
        if not ok or not isinstance(name, str) or not name.isidentifier():
            raise ParamError(f"{where}: parameter {what!r}: port {name!r} expects [size, unit] (size 0: scalar), got {show(v)}")
        out.append((name, v[0], v[1]))
    total = sum(max(1, s) for _, s, _ in out)
    if total != n:
        raise ParamError(f"{where}: parameter {what!r}: the ports have {total} entries in all, the system has {n}")
    return out


def resolve(ref: str, where: str) -> Any:
    """The object named by ``"package.module:attr"`` (ParamError naming the block otherwise)."""
    try:
        return import_target(ref, "parameter 'system'")
    except PluginError as e:
        raise ParamError(f"{where}: {e}") from None


class LTI(Block):
    """A linear (or python-control nonlinear) system: see the module docstring."""

    type_name = "lti"
    summary = "python-control system (ss, tf, nlsys) or matrices A, B, C, D / num, den"
    params = (
        Param("system", "str", "", "'package.module:attr': a control.StateSpace, TransferFunction or NonlinearIOSystem"),
        Param("A", "matrix", None, "n x n state matrix (instead of system)", unit="mixed"),
        Param("B", "matrix", None, "n x m input matrix", unit="mixed"),
        Param("C", "matrix", None, "p x n output matrix", unit="mixed"),
        Param("D", "matrix", None, "p x m feedthrough (default zeros)", unit="mixed"),
        Param("num", "vector", None, "SISO transfer-function numerator (highest power first)", unit="mixed"),
        Param("den", "vector", None, "SISO transfer-function denominator", unit="mixed"),
        Param("dt", "float", 0.0, "sample time of A, B, C, D or num/den (0: continuous)", unit="s", low=0.0),
        Param("x0", "vector", None, "initial state (default zeros)", unit="mixed"),
        Param("u0", "vector", None, "input offset: the system sees u - u0 (default zeros)", unit="mixed"),
        Param("y0", "vector", None, "output offset added to y (default zeros)", unit="mixed"),
        Param("unit_in", "str", "1", "unit of u (single input port)"),
        Param("unit_out", "str", "1", "unit of y (single output port)"),
        Param("inputs", "any", None, "named input ports {name: [size, unit]} splitting u, in order"),
        Param("outputs", "any", None, "named output ports {name: [size, unit]} splitting y, in order"),
        Param("params", "any", None, "params passed to a NonlinearIOSystem's updfcn/outfcn (default: its own)"),
    )

    def setup(self, p) -> None:
        where = f"block {self.name!r} (lti)"
        self._nl = None
        sys = self._system(p, where)
        if sys is None:  # NonlinearIOSystem
            n, m, q, dt = self._nl.nstates, self._nl.ninputs, self._nl.noutputs, self._nl.dt
            self._D = None
        else:
            self._A, self._B, self._C, self._D = (np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D))
            n, m, q, dt = self._A.shape[0], self._D.shape[1], self._D.shape[0], sys.dt
        if dt is True or (dt is not None and not (isinstance(dt, (int, float)) and dt >= 0)):
            raise ParamError(f"{where}: the system's dt is {dt!r}; a block needs continuous time (0) or a sample time > 0")
        self._u0 = self._offset(p.u0, m, "u0", where)
        self._y0 = self._offset(p.y0, q, "y0", where)
        x0 = p.x0 if p.x0 is not None else np.zeros(n)
        if x0.shape != (n,):
            raise ParamError(f"{where}: parameter 'x0' expects {n} numbers, got {x0.size}")
        ins = _ports(p.inputs, "u", m, p.unit_in, where, "inputs")
        outs = _ports(p.outputs, "y", q, p.unit_out, where, "outputs")
        feed = self._nl is not None or bool(np.any(self._D))
        for name, size, unit in ins:
            self.add_input(name, size, unit, "input" if len(ins) == 1 else f"part of u ({size or 1})")
        names = tuple(nm for nm, _, _ in ins)
        self._out_sizes = []
        for name, size, unit in outs:
            self.add_output(name, size, unit, "output" if len(outs) == 1 else f"part of y ({size or 1})",
                            depends=names if feed else ())
            self._out_sizes.append(size)
        if n:
            self.declare_state(x0, sample_time=float(dt) if dt else None)
        self._P = None
        if self._nl is None and p.inputs is None and p.outputs is None:
            c = np.ascontiguousarray
            self._P = (c(self._A), c(self._B), c(self._C), c(self._D), c(self._u0, dtype=float),
                       c(self._y0, dtype=float), np.zeros(n))

    def _system(self, p, where: str) -> Any:
        """The system as a StateSpace (None for a NonlinearIOSystem, kept in ``self._nl``)."""
        import control

        given = [k for k in ("A", "B", "C", "D", "num", "den") if getattr(p, k) is not None]
        if p.system:
            if given:
                raise ParamError(f"{where}: give either 'system' or {'/'.join(given)}, not both")
            obj = resolve(p.system, where)
            if isinstance(obj, (control.StateSpace, control.TransferFunction)):
                return control.ss(obj)
            if isinstance(obj, control.NonlinearIOSystem):
                self._nl, self._nlp = obj, (p.params if p.params is not None else getattr(obj, "params", {}))
                return None
            raise ParamError(f"{where}: parameter 'system' {p.system!r} is a {type(obj).__name__}; expected a "
                             "control.StateSpace, TransferFunction or NonlinearIOSystem")
        dt = p.dt if p.dt > 0 else 0
        try:
            if p.num is not None or p.den is not None:
                if p.num is None or p.den is None or any(getattr(p, k) is not None for k in "ABCD"):
                    raise ParamError(f"{where}: a transfer function needs both 'num' and 'den' (and no A, B, C, D)")
                return control.ss(control.tf(list(p.num), list(p.den), dt))
            if p.D is not None and p.A is None and p.B is None and p.C is None:
                return control.ss([], [], [], p.D, dt)  # a static gain
            if not given:
                return control.ss([], [], [], [[1.0]], dt)  # nothing given: y = u
            if p.A is None or p.B is None or p.C is None:
                raise ParamError(f"{where}: give 'system', or A, B and C (D optional), or D alone (a gain), or num and den")
            n, m, q = p.A.shape[0], p.B.shape[1], p.C.shape[0]
            D = p.D if p.D is not None else np.zeros((q, m))
            if p.A.shape != (n, n) or p.B.shape[0] != n or p.C.shape[1] != n or D.shape != (q, m):
                raise ParamError(f"{where}: inconsistent shapes A {p.A.shape}, B {p.B.shape}, C {p.C.shape}, D {D.shape}")
            return control.ss(p.A, p.B, p.C, D, dt)
        except (ValueError, TypeError, control.ControlArgument) as e:
            raise ParamError(f"{where}: {e}") from None

    @staticmethod
    def _offset(v: Any, n: int, name: str, where: str) -> np.ndarray:
        if v is None:
            return np.zeros(n)
        if v.shape != (n,):
            raise ParamError(f"{where}: parameter {name!r} expects {n} numbers, got {v.size}")
        return v

    def _u(self, u: tuple) -> np.ndarray:
        return np.concatenate([np.atleast_1d(np.asarray(v, dtype=float)).reshape(-1) for v in u]) - self._u0

    def _split(self, y: np.ndarray) -> tuple:
        out, k = [], 0
        for s in self._out_sizes:
            out.append(float(y[k]) if s == 0 else y[k:k + s].copy())
            k += max(1, s)
        return tuple(out)

    def kernel(self) -> Kernel | None:
        if self._P is None:
            return None
        if self.is_discrete:
            return Kernel(self._P, output=lti_output, update=lti_update)
        return Kernel(self._P, output=lti_output, derivatives=lti_derivatives if self._A.shape[0] else None)

    def output(self, t, x, u, p):
        if self._P is not None:
            y = np.empty(self._D.shape[0])
            lti_output(t, x, np.asarray(u[0], dtype=float), self._P, y)
            return (y,)
        du = self._u(u)
        if self._nl is not None:
            f = self._nl.outfcn
            y = np.asarray(f(t, x, du, self._nlp) if f is not None else x, dtype=float).reshape(-1)
        else:
            y = self._C @ x + self._D @ du
        return self._split(y + self._y0)

    def derivatives(self, t, x, u, p):
        return self._step(t, x, u)

    def update(self, t, x, u, p):
        return self._step(t, x, u)

    def _step(self, t, x, u) -> np.ndarray:
        if self._P is not None:
            out = np.empty(x.shape[0])
            lti_derivatives(t, x, np.asarray(u[0], dtype=float), self._P, out)
            return out
        du = self._u(u)
        if self._nl is not None:
            return np.asarray(self._nl.updfcn(t, x, du, self._nlp), dtype=float).reshape(-1)
        return self._A @ x + self._B @ du

"""Leader trajectories: the two of Section IV (analytic) and one from expressions in t.

Every leader outputs position p, velocity v, acceleration a, yaw psi and its first two
derivatives, all exact (the controller (26), (28) uses p_i'' and psi_i'').
"""
from __future__ import annotations

import math

import numpy as np

from quadform import Block, Param
from quadform.errors import ParamError
from quadform.kernel import Kernel, jitable, py_output


@jitable
def harmonic_output(t, x, P, p, v, a, psi, dpsi, ddpsi):
    """Kernel of ``HarmonicLeader``: p_k = offset_k + amplitude_k cos(omega_k t + phase_k) and its
    exact derivatives; psi = psi0. P = (offset, amplitude, omega, phase, psi0)."""
    offset, amplitude, omega, phase, psi0 = P
    for k in range(3):
        arg = omega[k] * t + phase[k]
        c, s = math.cos(arg), math.sin(arg)
        p[k] = offset[k] + amplitude[k] * c
        v[k] = -amplitude[k] * omega[k] * s
        a[k] = -amplitude[k] * (omega[k] * omega[k]) * c
    psi[0] = psi0
    dpsi[0] = 0.0
    ddpsi[0] = 0.0
    return 0


class _Leader(Block):
    def setup(self, p) -> None:
        self.add_output("p", 3, "m", "leader position p_i", depends=())
        self.add_output("v", 3, "m/s", "leader velocity p_i'", depends=())
        self.add_output("a", 3, "m/s^2", "leader acceleration p_i''", depends=())
        self.add_output("psi", (), "rad", "leader yaw psi_i", depends=())
        self.add_output("dpsi", (), "rad/s", "leader yaw rate psi_i'", depends=())
        self.add_output("ddpsi", (), "rad/s^2", "leader yaw acceleration psi_i''", depends=())


class HarmonicLeader(_Leader):
    """p_k(t) = offset_k + amplitude_k cos(omega_k t + phase_k), psi = psi0 (constant)."""

    type_name = "leader_harmonic"
    summary = "leader on a per-axis harmonic path"
    params = (
        Param("offset", "vector", [0.0, 0.0, 0.0], "per-axis offset", unit="m", shape=(3,)),
        Param("amplitude", "vector", [0.0, 0.0, 0.0], "per-axis amplitude", unit="m", shape=(3,)),
        Param("omega", "vector", [0.0, 0.0, 0.0], "per-axis angular frequency", unit="rad/s", shape=(3,)),
        Param("phase", "vector", [0.0, 0.0, 0.0], "per-axis phase", unit="rad", shape=(3,)),
        Param("psi0", "float", 0.0, "constant yaw psi_0", unit="rad"),
    )

    def output(self, t, x, u, p):
        return py_output(self, self.kernel(), t, x, u)[1]

    def kernel(self) -> Kernel:
        p = self.p
        return Kernel((p.offset, p.amplitude, p.omega, p.phase, p.psi0), output=harmonic_output)


_W = math.pi / 10


class LeaderIVA(HarmonicLeader):
    """Section IV-A: p_0 = [20 cos(pi t/10), 20 sin(pi t/10), 18 - 9 cos(pi t/10)] m, psi_0 = 0."""

    type_name = "leader_iv_a"
    summary = "leader of Section IV-A"
    params = tuple(
        Param(q.name, q.kind, d, q.doc, unit=q.unit, shape=q.shape)
        for q, d in zip(HarmonicLeader.params, ([0.0, 0.0, 18.0], [20.0, 20.0, 9.0], [_W, _W, _W],
                                                 [0.0, -math.pi / 2, math.pi], 0.0))
    )


class LeaderIVB(HarmonicLeader):
    """Section IV-B: p_0 = [5 cos(pi t/10), 4 sin(pi t/10), 10 + 5 sin(pi t/60)], psi_0 = 0."""

    type_name = "leader_iv_b"
    summary = "leader of Section IV-B"
    params = tuple(
        Param(q.name, q.kind, d, q.doc, unit=q.unit, shape=q.shape)
        for q, d in zip(HarmonicLeader.params, ([0.0, 0.0, 10.0], [5.0, 4.0, 5.0], [_W, _W, math.pi / 60],
                                                 [0.0, -math.pi / 2, -math.pi / 2], 0.0))
    )


class LeaderExpression(_Leader):
    """Leader from expressions in t (sympy syntax), differentiated exactly by sympy.

    Example: ``x: "20*cos(pi*t/10)"``, ``psi: "0.1*t"``.
    """

    type_name = "leader_expr"
    summary = "leader from expressions x(t), y(t), z(t), psi(t)"
    params = (
        Param("x", "str", "0", "x(t) in m"),
        Param("y", "str", "0", "y(t) in m"),
        Param("z", "str", "0", "z(t) in m"),
        Param("psi", "str", "0", "psi(t) in rad"),
    )

    def setup(self, p) -> None:
        import sympy

        t = sympy.Symbol("t", real=True)
        exprs = []
        for axis in ("x", "y", "z", "psi"):
            text = getattr(p, axis)
            try:
                e = sympy.sympify(text, locals={"t": t}, rational=False)
            except (sympy.SympifyError, SyntaxError, TypeError, ValueError) as err:
                raise ParamError(f"block {self.name!r} (leader_expr): parameter {axis!r}: cannot parse {text!r}: {err}") from None
            extra = e.free_symbols - {t}
            if extra:
                raise ParamError(f"block {self.name!r} (leader_expr): parameter {axis!r}: unknown symbol(s) "
                                 f"{', '.join(sorted(map(str, extra)))}; only t is allowed")
            exprs.append([e, sympy.diff(e, t), sympy.diff(e, t, 2)])
        self._funcs = [[sympy.lambdify(t, d, "math") for d in row] for row in exprs]
        self.expressions = exprs
        super().setup(p)

    def output(self, t, x, u, p):
        f = self._funcs
        vals = [[float(g(t)) for g in row] for row in f]
        pos = np.array([vals[0][0], vals[1][0], vals[2][0]])
        vel = np.array([vals[0][1], vals[1][1], vals[2][1]])
        acc = np.array([vals[0][2], vals[1][2], vals[2][2]])
        return pos, vel, acc, vals[3][0], vals[3][1], vals[3][2]

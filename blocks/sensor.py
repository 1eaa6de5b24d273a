"""The follower's limited-range measurement of its leader (Section II-B, II-D, (4)-(6), (12)).

This block is where losing the leader (l >= r_c) or a collision (l <= r_a) is detected: the
paper's safety condition 1) r_a < l(t) < r_c. It also outputs the unified formation error
e1 (12) and its rate, so that every controller (the proposed one, RB-SMC, ...) is measured the
same way (see ``metrics.formation_summary``).
"""
from __future__ import annotations

import math

import numpy as np

from quadform import Block, Param
from quadform.errors import ParamError, SimulationError
from quadform.kernel import Kernel, jitable, py_output

from .formation import clip_delta, formation_delta, formation_h, formation_rho, relative_measurement, wrap_angle

#: how far inside (-h, 1) delta is clipped in ``flag`` mode so that e1 stays finite
FLAG_EPS = 1e-9


@jitable
def sensor_kernel(t, x, p_leader, v_leader, psi_leader, dpsi_leader, p, v, P,
                  l, alpha, beta, e1, de1, margin_a, margin_c, in_range):
    """Kernel: the measurement (4), e1 (12) and e1' into the output arrays.

    P = (l_d, alpha_d, beta_d, r_a, r_c, eps, stop). Returns 1 if ``stop`` and
    r_a < l < r_c is violated (the block then raises), else 0. Outside the range, with ``eps``
    > 0 delta is clipped to (-h + eps, 1 - eps) so that e1, de1 stay finite; with eps = 0
    they are NaN. e1' = Upsilon1 (p_j' - p_i') - [0, 0, psi_i'] with Upsilon1 (under (18))
    written entry by entry.
    """
    l_d, alpha_d, beta_d, r_a, r_c, eps, stop = P
    l_ij, alpha_ij, beta_ij = relative_measurement(p_leader, psi_leader, p)
    h = formation_h(l_d, r_a, r_c)
    delta = formation_delta(l_ij, l_d, r_a)
    inside = r_a < l_ij < r_c
    l[0] = l_ij
    alpha[0] = alpha_ij
    beta[0] = beta_ij
    if inside or eps > 0.0:
        if not inside:
            delta = clip_delta(delta, h, eps)
        rho = formation_rho(delta, h, l_d, r_a, r_c)
        e1[0] = math.log((h + delta) / (h * (1.0 - delta)))
        e1[1] = alpha_d - alpha_ij
        e1[2] = wrap_angle(beta_d - beta_ij)
        sa, ca = math.sin(alpha_ij), math.cos(alpha_ij)
        ang = psi_leader - beta_ij
        c, s = math.cos(ang), math.sin(ang)
        w0, w1, w2 = v[0] - v_leader[0], v[1] - v_leader[1], v[2] - v_leader[2]
        de1[0] = (ca * c / rho) * w0 + (ca * s / rho) * w1 + (sa / rho) * w2
        de1[1] = (-sa * c / l_ij) * w0 + (-sa * s / l_ij) * w1 + (ca / l_ij) * w2
        de1[2] = (s / (l_ij * ca)) * w0 + (-c / (l_ij * ca)) * w1 - dpsi_leader
    else:
        for i in range(3):
            e1[i] = math.nan
            de1[i] = math.nan
    margin_a[0] = l_ij - r_a
    margin_c[0] = r_c - l_ij
    in_range[0] = 1.0 if inside else 0.0
    return 1 if (stop and not inside) else 0


@jitable
def sensor_indicators(t, x, p_leader, v_leader, psi_leader, dpsi_leader, p, v, P, z):
    """Zero-crossing functions (quadform.events): z = (l - r_a, r_c - l), both > 0 inside the
    safe range r_a < l < r_c. P as ``sensor_kernel``."""
    r_a, r_c = P[3], P[4]
    l_ij, _, _ = relative_measurement(p_leader, psi_leader, p)
    z[0] = l_ij - r_a
    z[1] = r_c - l_ij
    return 0


def sensor_outputs(p_leader, v_leader, psi_leader, dpsi_leader, p, v,
                   l_d, alpha_d, beta_d, r_a, r_c, eps):
    """Pure measurement: (l, alpha, beta, e1, de1, margin_a, margin_c, in_range).

    (4) for l, alpha, beta; (12) for e1; e1' = Upsilon1 (p_j' - p_i') - [0, 0, psi_i'] for de1.
    Outside r_a < l < r_c, e1 (12) does not exist: with ``eps`` > 0 delta is clipped to
    (-h + eps, 1 - eps) so that e1, de1 stay finite; with eps = 0 they are NaN.
    (``sensor_kernel`` returning a tuple.)
    """
    y = [np.empty(n) for n in (1, 1, 1, 3, 3, 1, 1, 1)]
    sensor_kernel(0.0, None, np.asarray(p_leader, dtype=float), np.asarray(v_leader, dtype=float), float(psi_leader),
                  float(dpsi_leader), np.asarray(p, dtype=float), np.asarray(v, dtype=float),
                  (l_d, alpha_d, beta_d, r_a, r_c, eps, False), *y)
    return y[0][0], y[1][0], y[2][0], y[3], y[4], y[5][0], y[6][0], y[7][0]


class FormationSensor(Block):
    """Limited-range relative measurement of follower j: l, alpha, beta (4), e1 (12), e1'.

    The bounds are zero-crossing functions (``l - r_a``, ``r_c - l``: ``quadform.events``), so in
    a fixed-step run the time at which l reaches r_a or r_c is located inside the step (to
    ``solver.event_tol``) and recorded as an event of this block; ``formation.t_violation`` of
    the summary is the first one.

    ``on_violation``: ``"stop"`` raises ``SimulationError`` (naming the block, the distance and
    the bound) at that located time -- where events are not located (``solve_ivp``, or
    ``locate: false``), at the first evaluation with l <= r_a or l >= r_c, possibly an
    intermediate RK4 stage; ``"flag"`` only sets ``in_range`` = 0 and keeps e1, de1 finite by
    clipping delta just inside (-h, 1) (also what the stages just past a located crossing see).
    """

    type_name = "formation_sensor"
    events_at_start = True  # a follower outside (r_a, r_c) at t_start violates from the start
    summary = "follower's limited-range measurement (4), unified error (12), range check r_a < l < r_c"
    params = (
        Param("l_d", "float", 6.0, "desired distance l_d (Section IV-A)", unit="m", positive=True),
        Param("alpha_d", "float", math.pi / 3, "desired incidence angle alpha_d", unit="rad", low=-math.pi / 2, high=math.pi / 2),
        Param("beta_d", "float", math.pi / 3, "desired bearing angle beta_d", unit="rad", low=-math.pi / 2, high=math.pi / 2),
        Param("r_a", "float", 2.0, "minimum avoidance range r_a", unit="m", low=0.0),
        Param("r_c", "float", 15.0, "maximum measurement range r_c", unit="m", positive=True),
        Param("on_violation", "str", "stop", "stop: raise SimulationError when r_a < l < r_c is violated; flag: only set in_range = 0",
              choices=("stop", "flag")),
        Param("locate", "bool", True, "locate the crossings of r_a and r_c as events (quadform.events)"),
    )

    def setup(self, p) -> None:
        if not (p.r_a < p.l_d < p.r_c):
            raise ParamError(f"block {self.name!r} (formation_sensor): need r_a < l_d < r_c (Assumption 2), "
                             f"got r_a={p.r_a}, l_d={p.l_d}, r_c={p.r_c}")
        self.add_input("p_leader", 3, "m", "leader position p_i")
        self.add_input("v_leader", 3, "m/s", "leader velocity p_i'")
        self.add_input("psi_leader", (), "rad", "leader yaw psi_i (transmitted)")
        self.add_input("dpsi_leader", (), "rad/s", "leader yaw rate psi_i'")
        self.add_input("p", 3, "m", "own position p_j")
        self.add_input("v", 3, "m/s", "own velocity p_j'")
        self.add_output("l", (), "m", "relative distance l_ij (4)")
        self.add_output("alpha", (), "rad", "incidence angle alpha_ij (4)")
        self.add_output("beta", (), "rad", "bearing angle beta_ij (4), in (-pi, pi]")
        self.add_output("e1", 3, "1", "unified formation error e1 (12) (e12, e13 in rad)")
        self.add_output("de1", 3, "1/s", "rate of e1: Upsilon1 (p_j' - p_i') - [0, 0, psi_i']")
        self.add_output("margin_a", (), "m", "l - r_a (> 0: no collision)")
        self.add_output("margin_c", (), "m", "r_c - l (> 0: leader in range)")
        self.add_output("in_range", (), "1", "1 if r_a < l < r_c, else 0")
        if p.locate:
            self.declare_indicators(["margin_a", "margin_c"])

    def _located(self) -> bool:
        return bool(self.p.locate and self.events_located)

    def kernel(self) -> Kernel:
        p = self.p
        stop = p.on_violation == "stop" and not self._located()  # located: handle_event stops the run
        eps = 0.0 if stop else FLAG_EPS
        return Kernel((p.l_d, p.alpha_d, p.beta_d, p.r_a, p.r_c, eps, stop), output=sensor_kernel,
                      indicators=sensor_indicators if p.locate else None)

    def indicators(self, t, x, u, p):
        z = np.empty(2)
        sensor_indicators(t, x, np.asarray(u[0], dtype=float), None, float(u[2]), 0.0, np.asarray(u[4], dtype=float),
                          None, self.kernel().params, z)
        return z

    def handle_event(self, t, x, u, p, cause):
        """l reached r_a or r_c (located): ``stop`` ends the run here; ``flag`` goes on."""
        if p.on_violation == "stop":
            l, _, _ = relative_measurement(np.asarray(u[0], dtype=float), float(u[2]), np.asarray(u[4], dtype=float))
            raise SimulationError(f"block {self.name!r} (formation_sensor): {self._why(l)} (crossing located)", t)
        return None

    def _why(self, l: float) -> str:
        p = self.p
        if not math.isfinite(l):
            return f"distance to the leader is not finite ({l})"
        if l <= p.r_a or (l - p.r_a < p.r_c - l):
            return f"distance to the leader l = {l:.6g} m <= r_a = {p.r_a:g} m (minimum avoidance range: collision)"
        return f"distance to the leader l = {l:.6g} m >= r_c = {p.r_c:g} m (maximum measurement range: leader lost)"

    def output(self, t, x, u, p):
        status, y = py_output(self, self.kernel(), t, x, u)
        if status:
            raise SimulationError(f"block {self.name!r} (formation_sensor): {self._why(y[0])}", t)
        return y

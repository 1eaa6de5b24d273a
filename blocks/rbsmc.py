r"""RB-SMC: the hierarchical baseline of Section IV-B (robust backstepping sliding-mode control).

The paper compares its controller with "the robust backstepping sliding mode control (RB-SMC)
method [32], which uses the hierarchical strategy", but does not write that law out (ERRATA,
"Gaps"). This module is quadform's documented version of it: a standard two-loop design in which
an outer position loop produces the total thrust F and desired roll/pitch, and an inner attitude
loop tracks them with the torque tau. Every equation below is implemented by a function of the
same name in this module.

Notation: follower j with position p, velocity v, Euler angles q = [phi, theta, psi] (ZYX) and
rates q'; leader i with p_i, v_i, a_i, psi_i, psi_i', psi_i''; nominal mass m, nominal diagonal
inertia J_n, G = [0, 0, g]. Gains are per-axis (element-wise products), sat(x) = clip(x, -1, 1).

1. Virtual reference (Section IV-B; ``virtual_reference``). With a = alpha_d, b = beta_d,
   c_l = l_d cos(a) and the angle w = psi_i - b,

       r  = [c_l cos w, c_l sin w, l_d sin a]                (x_r, y_r, z_r of Section IV-B)
       p_d = p_i - r                                          (by (5): p_i - p_j = r at l = l_d, ...)
       p_d'  = v_i - c_l psi_i' [-sin w, cos w, 0]
       p_d'' = a_i - c_l psi_i'' [-sin w, cos w, 0] + c_l psi_i'^2 [cos w, sin w, 0]

   (exact derivatives; l_d, alpha_d, beta_d are constants by Assumption 2).

2. Outer (position) loop, backstepping + sliding mode (``position_loop``). Errors
   e_p = p - p_d, e_v = v - p_d'; virtual velocity v* = p_d' - c_p e_p; sliding surface (the
   second backstepping error)

       s_p = v - v* = e_v + c_p e_p,
       a_c = p_d'' - c_p e_v - e_p - k_p s_p - eta_p sat(s_p / b_p).

   With V_p = (|e_p|^2 + |s_p|^2)/2 and the plant (1) under the hierarchical assumption
   R(q) u(F)/m = a_c + G, V_p' = -c_p|e_p|^2 - k_p|s_p|^2 - s_p^T(eta_p sat(s_p/b_p) - d/m):
   outside the boundary layer the switching term dominates d/m if eta_p > |d_k|/m per axis
   (the paper's d has |d_k| <= 1 N, so 1/4.34 = 0.23 m/s^2); inside, it acts as the extra
   linear gain eta_p/b_p (no chattering).

3. Thrust and desired attitude (``thrust_and_attitude``). u = a_c + G, then the tilt guard:
   u_z <- max(u_z, uz_min) and the horizontal part [u_x, u_y] is scaled down to at most
   u_z tan(tilt_max) (the thrust is never asked to point more than tilt_max from vertical;
   active only in large transients). With the desired yaw psi_d (constant),

       F       = m |u|                                                (unsaturated; (3) is a separate block)
       phi_c   = asin((u_x sin psi_d - u_y cos psi_d) / |u|)
       theta_c = atan2(u_x cos psi_d + u_y sin psi_d, u_z)

   which solve R([phi_c, theta_c, psi_d]) |u| = u exactly for the R of (1).

4. Command filter (derivatives of the desired angles; ``filter_derivatives``). phi_c, theta_c
   are passed through a second-order filter (damping zeta_f, critical by default; state
   x = [phi_f, theta_f, phi_f', theta_f'])

       q_f'' = -2 zeta_f omega_f q_f' - omega_f^2 (q_f - q_c),

   so q_d = [phi_f, theta_f, psi_d], q_d' = [phi_f', theta_f', 0] and q_d'' = [q_f'', 0] are all
   exact signals of the filter - no numerical differentiation (command-filtered backstepping).
   By default the filter starts at the command (q_f(0) = q_c(0), q_f'(0) = 0; ``filter_init``),
   which avoids a torque spike at t = 0 (ERRATA, "Gaps").

5. Inner (attitude) loop, backstepping + sliding mode on (2) with nominal inertia
   (``attitude_loop``). e_q = q - q_d (yaw error wrapped to (-pi, pi]), e_w = q' - q_d',

       s_q = e_w + c_q e_q,
       tau = J_n (q_d'' - c_q e_w - e_q - k_q s_q - eta_q sat(s_q / b_q)) - C_n(q')

   where C_n is C of (2) with J_n (first entry (J_y - J_z) theta' psi', ERRATA 6), optional. With
   J_n = J: s_q' = -e_q - k_q s_q - eta_q sat(s_q/b_q) + J^{-1} tau_d, and V_q = (|e_q|^2 +
   |s_q|^2)/2 decreases outside the layer if eta_q > |tau_d,k|/J_k (the paper's tau_d has
   |tau_d,k| <= 1 N*m: 12.2, 11.8, 7.3 rad/s^2).

The attitude loop must be much faster than the position loop for the hierarchical assumption
q = q_d to be approximately true; this is what makes the baseline need high attitude gains
(Section IV-B: "the hierarchical-strategy-based control method requires higher gains for
attitude controllers"). Tuning notes: tools/rbsmc_gains.md.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from quadform import Block, Param
from quadform.kernel import Kernel, jitable

from .plant import CORIOLIS_PHYSICAL, coriolis_coded

_PI = math.pi


@jitable
def sat(x: np.ndarray) -> np.ndarray:
    """Unit saturation, the boundary-layer replacement of sign(x)."""
    return np.clip(x, -1.0, 1.0)


@jitable
def virtual_reference(p_i: np.ndarray, v_i: np.ndarray, a_i: np.ndarray, psi_i: float, dpsi_i: float,
                      ddpsi_i: float, l_d: float, alpha_d: float, beta_d: float
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Desired position, velocity and acceleration of follower j (Section IV-B, step 1 above).

    p_d = p_i - [l_d cos(alpha_d) cos(psi_i - beta_d), l_d cos(alpha_d) sin(psi_i - beta_d),
    l_d sin(alpha_d)], differentiated exactly in time.
    """
    w = psi_i - beta_d
    cl = l_d * math.cos(alpha_d)
    cw, sw = math.cos(w), math.sin(w)
    r = np.array([cl * cw, cl * sw, l_d * math.sin(alpha_d)])
    tangent = np.array([-cl * sw, cl * cw, 0.0])  # dr/dw
    radial = np.array([cl * cw, cl * sw, 0.0])  # -d^2r/dw^2
    p_d = p_i - r
    v_d = v_i - dpsi_i * tangent
    a_d = a_i - ddpsi_i * tangent + dpsi_i * dpsi_i * radial
    return p_d, v_d, a_d


@jitable
def position_loop(p: np.ndarray, v: np.ndarray, p_d: np.ndarray, v_d: np.ndarray, a_d: np.ndarray,
                  c: np.ndarray, k: np.ndarray, eta: np.ndarray, boundary: np.ndarray) -> np.ndarray:
    """Commanded acceleration a_c of the outer backstepping/sliding-mode loop (step 2 above)."""
    e_p = p - p_d
    e_v = v - v_d
    s_p = e_v + c * e_p
    return a_d - c * e_v - e_p - k * s_p - eta * sat(s_p / boundary)


@jitable
def thrust_and_attitude(a_c: np.ndarray, m: float, g: float, psi_d: float, tilt_max: float,
                        uz_min: float) -> tuple[float, float, float]:
    """Total thrust F and commanded roll/pitch (phi_c, theta_c) from a_c (step 3 above)."""
    ux, uy, uz = float(a_c[0]), float(a_c[1]), float(a_c[2]) + g
    uz = max(uz, uz_min)
    h = math.sqrt(ux * ux + uy * uy)  # hypot, written so that Python and numba give the same bits
    h_max = uz * math.tan(tilt_max)
    if h > h_max:
        ux, uy = ux * h_max / h, uy * h_max / h
    norm = math.sqrt(ux * ux + uy * uy + uz * uz)
    sps, cps = math.sin(psi_d), math.cos(psi_d)
    s_phi = (ux * sps - uy * cps) / norm
    phi_c = math.asin(max(-1.0, min(1.0, s_phi)))
    theta_c = math.atan2(ux * cps + uy * sps, uz)
    return m * norm, phi_c, theta_c


@jitable
def filter_derivatives(xf: np.ndarray, q_c: tuple[float, float], omega: float, zeta: float) -> np.ndarray:
    """x_f' of the second-order command filter of step 4: x_f = [phi_f, theta_f, phi_f', theta_f']."""
    w2 = omega * omega
    return np.array([
        xf[2],
        xf[3],
        -2.0 * zeta * omega * xf[2] - w2 * (xf[0] - q_c[0]),
        -2.0 * zeta * omega * xf[3] - w2 * (xf[1] - q_c[1]),
    ])


@jitable
def wrap_angle(a: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    return a - 2.0 * _PI * math.floor((a + _PI) / (2.0 * _PI)) if not -_PI < a <= _PI else a


@jitable
def attitude_loop(q: np.ndarray, dq: np.ndarray, q_d: np.ndarray, dq_d: np.ndarray, ddq_d: np.ndarray,
                  J_n: np.ndarray, c: np.ndarray, k: np.ndarray, eta: np.ndarray, boundary: np.ndarray,
                  compensate_coriolis: bool) -> np.ndarray:
    """Torque tau of the inner backstepping/sliding-mode loop on (2) (step 5 above)."""
    e_q = q - q_d
    e_q[2] = wrap_angle(float(e_q[2]))
    e_w = dq - dq_d
    s_q = e_w + c * e_q
    tau = J_n * (ddq_d - c * e_w - e_q - k * s_q - eta * sat(s_q / boundary))
    if compensate_coriolis:
        tau = tau - coriolis_coded(dq, J_n, CORIOLIS_PHYSICAL)
    return tau


def _vec(name: str, default: list[float] | float, doc: str, unit: str = "", positive: bool = True) -> Param:
    """A per-axis gain vector (a scalar is broadcast); ``positive=False`` allows 0 (switching off)."""
    return Param(name, "vector", default, doc, unit=unit, shape=(3,), positive=positive,
                 low=None if positive else 0.0, broadcast=True)


_LEADER_INPUTS = ("p_leader", "v_leader", "a_leader", "psi_leader", "dpsi_leader", "ddpsi_leader")


class RBSMCController(Block):
    """RB-SMC baseline of Section IV-B: outer position SMC -> (F, phi_d, theta_d) -> inner attitude SMC -> tau.

    The control law is written out in this module's docstring (steps 1-5). Continuous state: the
    command filter of the desired roll and pitch, [phi_f, theta_f, phi_f', theta_f'].
    """

    type_name = "rbsmc"
    summary = "RB-SMC hierarchical baseline (backstepping sliding mode, outer position / inner attitude)"
    params = (
        # outer (position) loop, step 2
        _vec("c_pos", 1.0, "outer sliding-surface slope c_p (s_p = e_v + c_p e_p)", "1/s"),
        _vec("k_pos", 2.0, "outer reaching gain k_p", "1/s"),
        _vec("eta_pos", 0.5, "outer switching gain eta_p (> |d_k|/m = 0.23 for the paper's d; 0 = off)", "m/s^2", positive=False),
        _vec("boundary_pos", 0.1, "outer boundary-layer width b_p", "m/s"),
        # inner (attitude) loop, step 5
        _vec("c_att", 10.0, "inner sliding-surface slope c_q (s_q = e_w + c_q e_q)", "1/s"),
        _vec("k_att", 10.0, "inner reaching gain k_q", "1/s"),
        _vec("eta_att", 15.0, "inner switching gain eta_q (> |tau_d,k|/J_k = 12.2 for the paper's tau_d; 0 = off)", "rad/s^2", positive=False),
        _vec("boundary_att", 0.5, "inner boundary-layer width b_q", "rad/s"),
        # command filter, step 4
        Param("omega_f", "float", 20.0, "command-filter natural frequency omega_f", unit="rad/s", positive=True),
        Param("zeta_f", "float", 1.0, "command-filter damping ratio zeta_f", unit="1", positive=True),
        Param("filter_init", "str", "command", "filter start: 'command' (q_f(0) = q_c(0)) or 'zero'",
              choices=("command", "zero")),
        # nominal model
        Param("m", "float", 4.34, "nominal mass (known, Section II-A)", unit="kg", positive=True),
        _vec("J", [0.082, 0.0845, 0.1377], "nominal diagonal inertia J_n", "kg*m^2"),
        Param("g", "float", 9.8, "gravitational acceleration", unit="m/s^2", low=0.0),
        Param("compensate_coriolis", "bool", True, "subtract C_n(q') of (2) (ERRATA 6 form) in tau"),
        # formation (Section IV-B / IV-A) and guards
        Param("l_d", "float", 6.0, "desired distance l_d", unit="m", positive=True),
        Param("alpha_d", "float", math.pi / 3, "desired incidence angle alpha_d", unit="rad", low=-math.pi / 2, high=math.pi / 2),
        Param("beta_d", "float", math.pi / 3, "desired bearing angle beta_d", unit="rad"),
        Param("psi_d", "float", 0.0, "desired yaw psi_d (constant)", unit="rad"),
        Param("tilt_max", "float", math.pi / 4, "guard: max commanded tilt of the thrust from vertical",
              unit="rad", positive=True, high=1.5),
        Param("uz_min", "float", 1.0, "guard: lower bound on the commanded vertical specific thrust u_z",
              unit="m/s^2", positive=True),
    )

    def setup(self, p: Any) -> None:
        self.add_input("p_leader", 3, "m", "leader position p_i")
        self.add_input("v_leader", 3, "m/s", "leader velocity p_i'")
        self.add_input("a_leader", 3, "m/s^2", "leader acceleration p_i''")
        self.add_input("psi_leader", (), "rad", "leader yaw psi_i")
        self.add_input("dpsi_leader", (), "rad/s", "leader yaw rate psi_i'")
        self.add_input("ddpsi_leader", (), "rad/s^2", "leader yaw acceleration psi_i''")
        self.add_input("p", 3, "m", "own position p_j")
        self.add_input("v", 3, "m/s", "own velocity p_j'")
        self.add_input("q", 3, "rad", "own Euler angles [phi, theta, psi]")
        self.add_input("dq", 3, "rad/s", "own Euler-angle rates")
        outer = _LEADER_INPUTS + ("p", "v")
        self.add_output("F", (), "N", "total thrust command F (unsaturated)", depends=outer)
        self.add_output("tau", 3, "N*m", "torque command tau", depends=outer + ("q", "dq"))
        self.add_output("p_ref", 3, "m", "virtual reference p_d = p_i - [x_r, y_r, z_r]", depends=_LEADER_INPUTS)
        self.add_output("q_des", 3, "rad", "filtered desired attitude [phi_f, theta_f, psi_d] tracked by the inner loop",
                        depends=())
        self.declare_state([0.0, 0.0, 0.0, 0.0], ["phi_f", "theta_f", "dphi_f", "dtheta_f"])

    # -- shared computation -------------------------------------------------------------------
    def _outer(self, u: tuple, p: Any) -> tuple[np.ndarray, float, float, float]:
        """p_d, F, phi_c, theta_c from the inputs (steps 1-3)."""
        p_i, v_i, a_i, psi_i, dpsi_i, ddpsi_i, pos, vel = u[:8]
        p_d, v_d, a_d = virtual_reference(p_i, v_i, a_i, float(psi_i), float(dpsi_i), float(ddpsi_i),
                                          p.l_d, p.alpha_d, p.beta_d)
        a_c = position_loop(pos, vel, p_d, v_d, a_d, p.c_pos, p.k_pos, p.eta_pos, p.boundary_pos)
        F, phi_c, theta_c = thrust_and_attitude(a_c, p.m, p.g, p.psi_d, p.tilt_max, p.uz_min)
        return p_d, F, phi_c, theta_c

    # -- block behaviour ----------------------------------------------------------------------
    def initialize(self, t0: float, x0: np.ndarray, u: tuple, p: Any) -> np.ndarray:
        """Start the command filter at the command (``filter_init='command'``) or at zero."""
        if p.filter_init == "zero":
            return x0
        _, _, phi_c, theta_c = self._outer(u, p)
        return np.array([phi_c, theta_c, 0.0, 0.0])

    def output(self, t: float, x: np.ndarray, u: tuple, p: Any) -> tuple:
        p_d, F, phi_c, theta_c = self._outer(u, p)
        xf_dot = filter_derivatives(x, (phi_c, theta_c), p.omega_f, p.zeta_f)
        q_d = np.array([x[0], x[1], p.psi_d])
        dq_d = np.array([x[2], x[3], 0.0])
        ddq_d = np.array([xf_dot[2], xf_dot[3], 0.0])
        tau = attitude_loop(np.asarray(u[8], dtype=float), np.asarray(u[9], dtype=float), q_d, dq_d, ddq_d,
                            p.J, p.c_att, p.k_att, p.eta_att, p.boundary_att, p.compensate_coriolis)
        return F, tau, p_d, q_d

    def derivatives(self, t: float, x: np.ndarray, u: tuple, p: Any) -> np.ndarray:
        _, _, phi_c, theta_c = self._outer(u, p)
        return filter_derivatives(x, (phi_c, theta_c), p.omega_f, p.zeta_f)

    def kernel(self) -> Kernel:
        p = self.p
        return Kernel((p.c_pos, p.k_pos, p.eta_pos, p.boundary_pos, p.c_att, p.k_att, p.eta_att, p.boundary_att,
                       p.omega_f, p.zeta_f, p.m, p.J, p.g, p.compensate_coriolis, p.l_d, p.alpha_d, p.beta_d,
                       p.psi_d, p.tilt_max, p.uz_min), output=rbsmc_kernel, fused=True)


@jitable
def rbsmc_kernel(t, x, p_leader, v_leader, a_leader, psi_leader, dpsi_leader, ddpsi_leader, p, v, q, dq, P,
                 F, tau, p_ref, q_des, dx):
    """Fused kernel of ``RBSMCController``: steps 1-5 with the same functions as its methods."""
    (c_pos, k_pos, eta_pos, b_pos, c_att, k_att, eta_att, b_att, omega_f, zeta_f, m, J, g, comp,
     l_d, alpha_d, beta_d, psi_d, tilt_max, uz_min) = P
    p_d, v_d, a_d = virtual_reference(p_leader, v_leader, a_leader, psi_leader, dpsi_leader, ddpsi_leader,
                                      l_d, alpha_d, beta_d)
    a_c = position_loop(p, v, p_d, v_d, a_d, c_pos, k_pos, eta_pos, b_pos)
    Fc, phi_c, theta_c = thrust_and_attitude(a_c, m, g, psi_d, tilt_max, uz_min)
    xf_dot = filter_derivatives(x, (phi_c, theta_c), omega_f, zeta_f)
    q_d = np.array([x[0], x[1], psi_d])
    dq_d = np.array([x[2], x[3], 0.0])
    ddq_d = np.array([xf_dot[2], xf_dot[3], 0.0])
    tq = attitude_loop(q, dq, q_d, dq_d, ddq_d, J, c_att, k_att, eta_att, b_att, comp)
    F[0] = Fc
    for i in range(3):
        tau[i] = tq[i]
        p_ref[i] = p_d[i]
        q_des[i] = q_d[i]
    for i in range(4):
        dx[i] = xf_dot[i]
    return 0

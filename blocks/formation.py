"""Leader-follower formation kinematics and the unified formation error of the paper.

Pure functions of floats and small float arrays (no Python objects, no dicts, no strings),
written so that ``numba.njit`` can compile them unchanged later. Notation (Section II-B, III):
subscript i is the leader, j the follower; ``r = p_i - p_j`` is the leader's position relative
to the follower.

* (4)  l = |p_i - p_j|, alpha = atan((z_i - z_j)/sqrt(dx^2 + dy^2)), beta = psi_i - atan2(dy, dx)
* (5)  p_i - p_j = l [cos a cos(psi_i - b), cos a sin(psi_i - b), sin a]
* (6)  l', alpha', beta'
* (12) e1 = [ln((h + delta)/(h (1 - delta))), alpha_d - alpha, beta_d - beta]
* h, delta (under (12)), rho (under (18))
* Upsilon1 (under (18)) and its inverse (10): e1' = Upsilon1 (p_j' - p_i') - [0, 0, psi_i']
* Upsilon2 = diag(sec^2 phi, sec^2 theta, 1) (under (18)), its inverse (11)
* Upsilon3 (after (26)), the state transformation (8) and R-bar of (9).

Choices: (4) prints ``arctan((y_i - y_j)/(x_i - x_j))``; (5) needs the full angle psi_i - beta,
so ``atan2`` is used and beta is wrapped to (-pi, pi].
"""
from __future__ import annotations

import math

import numpy as np

from quadform.kernel import jitable

TWO_PI = 2.0 * math.pi


@jitable
def wrap_angle(a: float) -> float:
    """a wrapped to (-pi, pi] (unchanged if already there)."""
    if -math.pi < a <= math.pi:
        return a
    b = a - TWO_PI * math.floor((a + math.pi) / TWO_PI)  # in [-pi, pi)
    return math.pi if b == -math.pi else b


# -- (4)-(6): relative measurement -----------------------------------------------------------
@jitable
def relative_measurement(p_leader: np.ndarray, psi_leader: float, p: np.ndarray) -> tuple[float, float, float]:
    """(4): distance l, incidence alpha and bearing beta of leader i seen from follower j."""
    dx = p_leader[0] - p[0]
    dy = p_leader[1] - p[1]
    dz = p_leader[2] - p[2]
    rxy = math.sqrt(dx * dx + dy * dy)
    l = math.sqrt(rxy * rxy + dz * dz)
    alpha = math.atan2(dz, rxy)  # = arctan(dz / rxy) since rxy >= 0
    beta = wrap_angle(psi_leader - math.atan2(dy, dx))
    return l, alpha, beta


@jitable
def relative_position(l: float, alpha: float, beta: float, psi_leader: float) -> np.ndarray:
    """(5): p_i - p_j from (l, alpha, beta) and the leader's yaw (inverse of (4))."""
    ca = math.cos(alpha)
    ang = psi_leader - beta
    return np.array([l * ca * math.cos(ang), l * ca * math.sin(ang), l * math.sin(alpha)])


@jitable
def measurement_rates(l: float, alpha: float, beta: float, psi_leader: float, dpsi_leader: float,
                      v_leader: np.ndarray, v: np.ndarray) -> tuple[float, float, float]:
    """(6): l', alpha', beta' from the relative velocity p_i' - p_j'."""
    dvx = v_leader[0] - v[0]
    dvy = v_leader[1] - v[1]
    dvz = v_leader[2] - v[2]
    sa, ca = math.sin(alpha), math.cos(alpha)
    ang = psi_leader - beta
    c, s = math.cos(ang), math.sin(ang)
    dl = sa * dvz + ca * c * dvx + ca * s * dvy
    dalpha = (ca * dvz - sa * c * dvx - sa * s * dvy) / l
    dbeta = dpsi_leader + (s * dvx - c * dvy) / (l * ca)
    return dl, dalpha, dbeta


# -- (12): unified formation error --------------------------------------------------------------
@jitable
def formation_h(l_d: float, r_a: float, r_c: float) -> float:
    """h_ij = (r_c - l_d)/(l_d - r_a) (under (12)); > 0 by Assumption 2."""
    return (r_c - l_d) / (l_d - r_a)


@jitable
def formation_delta(l: float, l_d: float, r_a: float) -> float:
    """delta_ij = (l_d - l)/(l_d - r_a) (under (12)); r_a < l < r_c  <=>  -h < delta < 1 (Remark 3)."""
    return (l_d - l) / (l_d - r_a)


@jitable
def formation_rho(delta: float, h: float, l_d: float, r_a: float, r_c: float) -> float:
    """rho_ij = (1 - delta)(h + delta)(l_d - r_a)^2/(r_c - r_a) (under (18)); d e11/d l = -1/rho."""
    return (1.0 - delta) * (h + delta) * ((l_d - r_a) * (l_d - r_a)) / (r_c - r_a)


@jitable
def clip_delta(delta: float, h: float, eps: float) -> float:
    """delta kept inside (-h + eps, 1 - eps) so that e11 and rho stay finite outside the range.

    Only used where a value must be produced although r_a < l < r_c is violated (sensor in
    ``flag`` mode); with eps = 0 it is the identity inside the range.
    """
    lo = -h + eps
    hi = 1.0 - eps
    return lo if delta < lo else (hi if delta > hi else delta)


@jitable
def unified_error(l: float, alpha: float, beta: float, l_d: float, alpha_d: float, beta_d: float,
                  r_a: float, r_c: float, eps: float = 0.0) -> np.ndarray:
    """(12): e1 = [ln((h + delta)/(h (1 - delta))), alpha_d - alpha, beta_d - beta].

    e11 is 0 at l = l_d, -> +inf as l -> r_a and -> -inf as l -> r_c. ``eps`` > 0 clips delta
    (see ``clip_delta``); the default 0 is the paper's expression (NaN/inf outside the range).
    """
    e11, e12, e13 = unified_error_terms(l, alpha, beta, l_d, alpha_d, beta_d, r_a, r_c, eps)
    return np.array([e11, e12, e13])


@jitable
def unified_error_terms(l: float, alpha: float, beta: float, l_d: float, alpha_d: float, beta_d: float,
                        r_a: float, r_c: float, eps: float = 0.0) -> tuple[float, float, float]:
    """(12) as three floats (``unified_error`` without the array)."""
    h = formation_h(l_d, r_a, r_c)
    d = formation_delta(l, l_d, r_a)
    if eps > 0.0:
        d = clip_delta(d, h, eps)
    e11 = math.log((h + d) / (h * (1.0 - d)))
    return e11, alpha_d - alpha, wrap_angle(beta_d - beta)


@jitable
def upsilon1(l: float, alpha: float, beta: float, psi_leader: float, rho: float) -> np.ndarray:
    """Upsilon1 (under (18)): e1' = Upsilon1 (p_j' - p_i') - [0, 0, psi_i']."""
    sa, ca = math.sin(alpha), math.cos(alpha)
    ang = psi_leader - beta
    c, s = math.cos(ang), math.sin(ang)
    Y = np.empty((3, 3))
    Y[0, 0] = ca * c / rho
    Y[0, 1] = ca * s / rho
    Y[0, 2] = sa / rho
    Y[1, 0] = -sa * c / l
    Y[1, 1] = -sa * s / l
    Y[1, 2] = ca / l
    Y[2, 0] = s / (l * ca)
    Y[2, 1] = -c / (l * ca)
    Y[2, 2] = 0.0
    return Y


@jitable
def upsilon1_inv(l: float, alpha: float, beta: float, psi_leader: float, rho: float) -> np.ndarray:
    """(10): the inverse of Upsilon1 as printed (the columns are rho u_l, l u_alpha, l cos(a) u_beta)."""
    sa, ca = math.sin(alpha), math.cos(alpha)
    ang = psi_leader - beta
    c, s = math.cos(ang), math.sin(ang)
    Y = np.empty((3, 3))
    Y[0, 0] = rho * ca * c
    Y[0, 1] = -l * sa * c
    Y[0, 2] = l * ca * s
    Y[1, 0] = rho * ca * s
    Y[1, 1] = -l * sa * s
    Y[1, 2] = -l * ca * c
    Y[2, 0] = rho * sa
    Y[2, 1] = l * ca
    Y[2, 2] = 0.0
    return Y


@jitable
def error_rate(Y1: np.ndarray, v_leader: np.ndarray, v: np.ndarray, dpsi_leader: float) -> np.ndarray:
    """e1' = Upsilon1 (p_j' - p_i') - [0, 0, psi_i'] (from (4)-(6) and (12))."""
    de = Y1 @ (v - v_leader)
    de[2] -= dpsi_leader
    return de


# -- (8), (9), (11), Upsilon2, Upsilon3: the state transformation ------------------------------
@jitable
def transform(phi: float, theta: float, psi: float) -> np.ndarray:
    """(8): q-bar = [tan phi, tan theta, psi] (valid for |phi|, |theta| < pi/2)."""
    return np.array([math.tan(phi), math.tan(theta), psi])


@jitable
def r_bar(phi_bar: float, theta_bar: float, psi: float) -> np.ndarray:
    """R-bar(q-bar) of (9)."""
    st = math.sqrt(1.0 + theta_bar * theta_bar)
    sp, cp = math.sin(psi), math.cos(psi)
    return np.array([phi_bar * st * sp + theta_bar * cp, theta_bar * sp - phi_bar * st * cp, 1.0])


@jitable
def transformed_acceleration(phi_bar: float, theta_bar: float, psi: float, u: float, m: float,
                             d: np.ndarray, g: float) -> np.ndarray:
    """(9): p_j'' = R-bar u/(m sqrt(1+phi_bar^2) sqrt(1+theta_bar^2)) + d/m - G."""
    k = u / (m * math.sqrt(1.0 + phi_bar * phi_bar) * math.sqrt(1.0 + theta_bar * theta_bar))
    a = r_bar(phi_bar, theta_bar, psi) * k + d / m
    a[2] -= g
    return a


@jitable
def upsilon2(phi: float, theta: float) -> np.ndarray:
    """Upsilon2 = diag(sec^2 phi, sec^2 theta, 1) (under (18)): q-bar' = Upsilon2 q'."""
    cph, cth = math.cos(phi), math.cos(theta)
    return np.array([1.0 / (cph * cph), 1.0 / (cth * cth), 1.0])


@jitable
def upsilon2_inv(phi: float, theta: float) -> np.ndarray:
    """(11): diag(cos^2 phi, cos^2 theta, 1) (diagonal returned as a vector)."""
    cph, cth = math.cos(phi), math.cos(theta)
    return np.array([cph * cph, cth * cth, 1.0])


@jitable
def upsilon3(zeta3: float, theta_bar: float, psi: float) -> np.ndarray:
    """Upsilon3 (after (26)): R-bar zeta3 = Upsilon3 q-bar + [0, 0, zeta3] (see (30)).

    Its third row (and third column) is zero.
    """
    st = math.sqrt(1.0 + theta_bar * theta_bar)
    sp, cp = math.sin(psi), math.cos(psi)
    Y = np.zeros((3, 3))
    Y[0, 0] = zeta3 * st * sp
    Y[0, 1] = zeta3 * cp
    Y[1, 0] = -zeta3 * st * cp
    Y[1, 1] = zeta3 * sp
    return Y


@jitable
def virtual_attitude(zeta1: float, zeta2: float, zeta3: float, theta_bar: float, psi: float) -> tuple[float, float]:
    """(21)-(22): eta1 such that Upsilon3(zeta3, theta_bar, psi) [eta1; 0] = [zeta1; zeta2; 0]."""
    sp, cp = math.sin(psi), math.cos(psi)
    eta11 = (zeta1 * sp - zeta2 * cp) / (zeta3 * math.sqrt(1.0 + theta_bar * theta_bar))
    eta12 = (zeta1 * cp + zeta2 * sp) / zeta3
    return eta11, eta12


@jitable
def tilt_deg(phi: float, theta: float) -> float:
    """Tilt of the body z axis from the vertical, arccos(cos phi cos theta), in degrees."""
    c = math.cos(phi) * math.cos(theta)
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))

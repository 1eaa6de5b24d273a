"""Identities of the formation kinematics (4)-(6), (8)-(12), (21)-(22), (26) ('hold' list of
ERRATA.md), checked by finite differences and random states.

Tolerances: central differences with step h have truncation error ~h^2 |f'''|/6 and rounding
error ~eps |f|/h; with h = 1e-5 and |f'''| = O(10) both are below ~1e-8, so 1e-6 (relative
to the size of the compared quantity) leaves a wide margin while a wrong formula (errors of
order 1e-2 and larger in every case below) fails clearly.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from quadform_blocks import formation as fm
from quadform_blocks.plant import thrust_direction
from quadform_blocks.proposed import ProposedController, proposed_eval

RNG = np.random.default_rng(12345)
L_D, R_A, R_C = 6.0, 2.0, 15.0
H = 1e-5
TOL = 1e-6


def central(f, t, h=H):
    return (np.asarray(f(t + h)) - np.asarray(f(t - h))) / (2 * h)


def random_angles():
    """alpha in (-1.2, 1.2) (away from +-pi/2 where beta is undefined), beta, psi_i."""
    return RNG.uniform(-1.2, 1.2), RNG.uniform(-math.pi, math.pi), RNG.uniform(-math.pi, math.pi)


# -- (4), (5), (6) ------------------------------------------------------------------------------
@pytest.mark.parametrize("k", range(20))
def test_kinematics_5_inverts_4(k):
    p_i = RNG.uniform(-20, 20, 3)
    p_j = RNG.uniform(-20, 20, 3)
    psi = RNG.uniform(-math.pi, math.pi)
    l, a, b = fm.relative_measurement(p_i, psi, p_j)
    assert np.allclose(fm.relative_position(l, a, b, psi), p_i - p_j, atol=1e-12 * max(1.0, l))
    # and (4) inverts (5): back from (l, alpha, beta) to the same measurement
    l2 = RNG.uniform(R_A, R_C)
    a2, b2, psi2 = random_angles()
    r = fm.relative_position(l2, a2, b2, psi2)
    got = fm.relative_measurement(p_j + r, psi2, p_j)
    assert got[0] == pytest.approx(l2, rel=1e-12)
    assert got[1] == pytest.approx(a2, abs=1e-12)
    assert fm.wrap_angle(got[2] - b2) == pytest.approx(0.0, abs=1e-12)


def _trajectory(seed):
    """Smooth leader/follower paths with their exact derivatives, and the leader's yaw."""
    r = np.random.default_rng(seed)
    A, w, ph = r.uniform(0.5, 2.0, (2, 3)), r.uniform(0.3, 1.5, (2, 3)), r.uniform(0, 6.3, (2, 3))
    base_j = np.array([0.0, 0.0, 0.0])
    base_i = np.array([4.0, -3.0, 3.5])  # keeps l in (r_a, r_c) and alpha away from +-pi/2
    yaw = r.uniform(-1.0, 1.0, 3)  # psi_i = y0 + y1 sin(y2 t) ... smooth and non-trivial

    def p(t, who, d=0):
        k = 0 if who == "i" else 1
        base = base_i if who == "i" else base_j
        arg = w[k] * t + ph[k]
        if d == 0:
            return base + A[k] * np.sin(arg)
        if d == 1:
            return A[k] * w[k] * np.cos(arg)
        return -A[k] * w[k] ** 2 * np.sin(arg)

    def psi(t, d=0):
        if d == 0:
            return yaw[0] + yaw[1] * math.sin(2.0 * t) + yaw[2] * t
        if d == 1:
            return 2.0 * yaw[1] * math.cos(2.0 * t) + yaw[2]
        return -4.0 * yaw[1] * math.sin(2.0 * t)

    return p, psi


@pytest.mark.parametrize("seed", range(5))
def test_rates_6_are_derivatives_of_4(seed):
    p, psi = _trajectory(seed)
    for t in (0.3, 1.7, 2.9):
        meas = lambda s: np.array(fm.relative_measurement(p(s, "i"), psi(s), p(s, "j")))
        num = central(meas, t)
        l, a, b = meas(t)
        ana = np.array(fm.measurement_rates(l, a, b, psi(t), psi(t, 1), p(t, "i", 1), p(t, "j", 1)))
        assert np.allclose(ana, num, rtol=TOL, atol=TOL)


# -- (12), rho, Upsilon1, (10) ----------------------------------------------------------------------
@pytest.mark.parametrize("l", np.linspace(2.1, 14.9, 15))
def test_de11_dl_is_minus_one_over_rho(l):
    e11 = lambda s: fm.unified_error(s, 0.3, 0.2, L_D, 0.5, 0.1, R_A, R_C)[0]
    h = fm.formation_h(L_D, R_A, R_C)
    rho = fm.formation_rho(fm.formation_delta(l, L_D, R_A), h, L_D, R_A, R_C)
    assert central(e11, l) == pytest.approx(-1.0 / rho, rel=TOL)


def test_range_iff_delta_bounds_remark_3():
    h = fm.formation_h(L_D, R_A, R_C)
    for l in np.linspace(0.0, 20.0, 401):
        d = fm.formation_delta(l, L_D, R_A)
        assert (R_A < l < R_C) == (-h < d < 1.0)


@pytest.mark.parametrize("seed", range(5))
def test_error_rate_is_upsilon1_times_relative_velocity(seed):
    """e1' = Upsilon1 (p_j' - p_i') - [0, 0, psi_i'] (from (4)-(6) and (12))."""
    p, psi = _trajectory(seed)
    alpha_d, beta_d = 0.7, -0.4

    def e1(s):
        l, a, b = fm.relative_measurement(p(s, "i"), psi(s), p(s, "j"))
        return fm.unified_error(l, a, b, L_D, alpha_d, beta_d, R_A, R_C)

    for t in (0.2, 1.1, 2.4):
        l, a, b = fm.relative_measurement(p(t, "i"), psi(t), p(t, "j"))
        h = fm.formation_h(L_D, R_A, R_C)
        rho = fm.formation_rho(fm.formation_delta(l, L_D, R_A), h, L_D, R_A, R_C)
        Y1 = fm.upsilon1(l, a, b, psi(t), rho)
        ana = fm.error_rate(Y1, p(t, "i", 1), p(t, "j", 1), psi(t, 1))
        assert np.allclose(ana, central(e1, t), rtol=TOL, atol=TOL)


@pytest.mark.parametrize("k", range(20))
def test_upsilon1_times_10_is_identity(k):
    l = RNG.uniform(R_A + 0.01, R_C - 0.01)
    a, b, psi = random_angles()
    h = fm.formation_h(L_D, R_A, R_C)
    rho = fm.formation_rho(fm.formation_delta(l, L_D, R_A), h, L_D, R_A, R_C)
    Y1, Y1i = fm.upsilon1(l, a, b, psi, rho), fm.upsilon1_inv(l, a, b, psi, rho)
    assert np.allclose(Y1 @ Y1i, np.eye(3), atol=1e-12)
    assert np.allclose(Y1i @ Y1, np.eye(3), atol=1e-12)


# -- (8), (9), Upsilon2, (11), Upsilon3, (21)-(22), (26) -------------------------------------------
@pytest.mark.parametrize("k", range(20))
def test_9_equals_1_under_8(k):
    phi, theta = RNG.uniform(-1.5, 1.5, 2)
    psi = RNG.uniform(-math.pi, math.pi)
    u, m, g = RNG.uniform(20, 100), 4.34, 9.8
    d = RNG.uniform(-1, 1, 3)
    qb = fm.transform(phi, theta, psi)
    acc9 = fm.transformed_acceleration(qb[0], qb[1], qb[2], u, m, d, g)
    acc1 = thrust_direction(phi, theta, psi) * u / m + d / m - np.array([0, 0, g])
    assert np.allclose(acc9, acc1, rtol=1e-12, atol=1e-12)


def test_upsilon2_and_11():
    """q_bar' = Upsilon2 q' (FD along a path) and (11) is its inverse."""
    q = lambda t: np.array([1.2 * math.sin(t), 0.9 * math.cos(1.3 * t), 0.4 * t])
    dq = lambda t: np.array([1.2 * math.cos(t), -0.9 * 1.3 * math.sin(1.3 * t), 0.4])
    for t in (0.1, 0.8, 2.0):
        qb = lambda s: fm.transform(*q(s))
        phi, theta, _ = q(t)
        assert np.allclose(fm.upsilon2(phi, theta) * dq(t), central(qb, t), rtol=TOL, atol=TOL)
        assert np.allclose(fm.upsilon2(phi, theta) * fm.upsilon2_inv(phi, theta), 1.0, atol=1e-12)


@pytest.mark.parametrize("k", range(20))
def test_30_rbar_zeta3_equals_upsilon3_qbar_plus_zeta3(k):
    """R_bar zeta3 = Upsilon3 q_bar + [0, 0, zeta3] (first line of (30))."""
    phib, thb = RNG.uniform(-3, 3, 2)
    psi, z3 = RNG.uniform(-math.pi, math.pi), RNG.uniform(0.5, 30)
    lhs = fm.r_bar(phib, thb, psi) * z3
    rhs = fm.upsilon3(z3, thb, psi) @ np.array([phib, thb, psi]) + np.array([0, 0, z3])
    assert np.allclose(lhs, rhs, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("k", range(20))
def test_21_22_invert_upsilon3(k):
    z1, z2 = RNG.uniform(-20, 20, 2)
    z3, thb, psi = RNG.uniform(0.5, 30), RNG.uniform(-3, 3), RNG.uniform(-math.pi, math.pi)
    e11, e12 = fm.virtual_attitude(z1, z2, z3, thb, psi)
    Y3 = fm.upsilon3(z3, thb, psi)
    assert np.allclose(Y3 @ np.array([e11, e12, RNG.normal()]), [z1, z2, 0.0], rtol=1e-12, atol=1e-11)
    assert np.all(Y3[2] == 0.0)


def _random_inputs(r):
    l = r.uniform(3.0, 14.0)
    a, b = r.uniform(-1.2, 1.2), r.uniform(-1.2, 1.2)
    return dict(l=l, alpha=a, beta=b, v_i=r.normal(size=3), a_i=r.normal(size=3), psi_i=r.uniform(-0.5, 0.5),
                dpsi_i=r.normal(), ddpsi_i=r.normal(), p=r.normal(size=3) * 10, v=r.normal(size=3),
                q=r.uniform(-0.8, 0.8, 3), dq=r.normal(size=3))


@pytest.mark.parametrize("seed", range(10))
def test_zeta3_of_remark5_follows_from_26(seed):
    """zeta3 = g + z_i'' - k1 (rho E11 sin a + l E12 cos a): the third row of (26), because the
    third row of Upsilon3 is zero -- for any xi2 and any Upsilon3. Checked on the controller."""
    r = np.random.default_rng(seed)
    ctrl = ProposedController("c", guards="none")
    c = ctrl._c
    x = r.normal(size=ctrl.n_states) * 0.3
    inp = _random_inputs(r)
    out, _ = proposed_eval(x, inp["l"], inp["alpha"], inp["beta"], inp["v_i"], inp["a_i"], inp["psi_i"],
                           inp["dpsi_i"], inp["ddpsi_i"], inp["p"], inp["v"], inp["q"], inp["dq"], c)
    zeta = out[6]
    # the full (26) with the controller's own zeta3 in Upsilon3
    h = fm.formation_h(c.l_d, c.r_a, c.r_c)
    rho = fm.formation_rho(fm.formation_delta(inp["l"], c.l_d, c.r_a), h, c.l_d, c.r_a, c.r_c)
    e1 = fm.unified_error(inp["l"], inp["alpha"], inp["beta"], c.l_d, c.alpha_d, c.beta_d, c.r_a, c.r_c)
    Y1 = fm.upsilon1(inp["l"], inp["alpha"], inp["beta"], inp["psi_i"], rho)
    E = fm.error_rate(Y1, inp["v_i"], inp["v"], inp["dpsi_i"]) + c.Lambda1 * e1
    Y1i = fm.upsilon1_inv(inp["l"], inp["alpha"], inp["beta"], inp["psi_i"], rho)
    k1 = out[11]
    Y3 = fm.upsilon3(zeta[2], math.tan(inp["q"][1]), inp["q"][2])
    full = np.array([0, 0, c.g]) + inp["a_i"] - Y1i @ (k1 * E - np.array([0, 0, inp["ddpsi_i"]])) - Y3 @ x[8:11]
    assert np.allclose(zeta, full, rtol=1e-10, atol=1e-10)
    remark5 = c.g + inp["a_i"][2] - k1 * (rho * E[0] * math.sin(inp["alpha"]) + inp["l"] * E[1] * math.cos(inp["alpha"]))
    assert zeta[2] == pytest.approx(remark5, rel=1e-12, abs=1e-12)
    # and eta1 (21)-(22) solves Upsilon3 [eta1; 0] = [zeta1; zeta2; 0] for that zeta
    eta1 = out[7]
    assert np.allclose(Y3 @ np.array([eta1[0], eta1[1], 0.0]), [zeta[0], zeta[1], 0.0], rtol=1e-10, atol=1e-10)
    # (24): F = m zeta3 sqrt(1 + phi_bar^2) sqrt(1 + theta_bar^2)
    F = c.m * zeta[2] / (math.cos(inp["q"][0]) * math.cos(inp["q"][1]))
    assert out[0] == pytest.approx(F, rel=1e-12)


def test_singularity_rule_28_as_written():
    """(28): k1 = k1_bar + 1 exactly when k1_bar == (g + z_i'')/(rho E11 sin a + l E12 cos a),
    and then zeta3 = -(rho E11 sin a + l E12 cos a) != 0 (Remark 5)."""
    ctrl = ProposedController("c", guards="none")
    c = ctrl._c
    x = np.zeros(ctrl.n_states)
    l, a, b = 6.0, c.alpha_d, c.beta_d  # e1 = 0, so E = e1'; choose v so that D = (g + z_i'')/k1_bar
    h = fm.formation_h(c.l_d, c.r_a, c.r_c)
    rho = fm.formation_rho(0.0, h, c.l_d, c.r_a, c.r_c)
    Y1 = fm.upsilon1(l, a, b, 0.0, rho)
    a_i = np.array([0.0, 0.0, 0.2])
    D_target = (c.g + a_i[2]) / c.k1_bar
    # E = Y1 dv (dpsi = 0); D = rho E0 sin a + l E1 cos a = w . dv with w = (rho sin a, l cos a, 0) Y1
    wv = np.array([rho * math.sin(a), l * math.cos(a), 0.0]) @ Y1
    dv = wv * (D_target / (wv @ wv))
    D = rho * (Y1 @ dv)[0] * math.sin(a) + l * (Y1 @ dv)[1] * math.cos(a)
    args = (x, l, a, b, np.zeros(3), a_i, 0.0, 0.0, 0.0, np.zeros(3), dv, np.zeros(3), np.zeros(3), c)
    out, _ = proposed_eval(*args)
    if c.k1_bar == (c.g + a_i[2]) / D:  # exact equality reached (it is, for these numbers)
        assert out[11] == c.k1_bar + 1.0
        assert out[6][2] == pytest.approx(-D, rel=1e-12)
    else:  # pragma: no cover - rounding prevented exact equality; the rule must then not fire
        assert out[11] == c.k1_bar
    # away from the singular set the rule leaves k1 = k1_bar
    out2, _ = proposed_eval(x, l, a, b, np.zeros(3), a_i, 0.0, 0.0, 0.0, np.zeros(3), 0.5 * dv, np.zeros(3), np.zeros(3), c)
    assert out2[11] == c.k1_bar

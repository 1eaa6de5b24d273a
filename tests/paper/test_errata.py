"""One test per typo decision of ERRATA.md: each shows why the printed form is wrong and that
the corrected form (the one implemented) is consistent with the rest of the paper.

ERRATA 6 (Coriolis term of the plant (2)) is tested with the plant, not here.

Tolerances: derivatives are central differences with step 1e-5 (truncation ~1e-10 x |f'''|,
rounding ~1e-11 / 1e-5); 1e-6 is far above both and far below the discrepancies of the printed
forms (each checked here to be > 1e-2).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from quadform_blocks import formation as fm
from quadform_blocks.leader import LeaderIVA
from quadform_blocks.plant import coriolis
from quadform_blocks.proposed import ProposedController, proposed_eval

H = 1e-5
TOL = 1e-6
BIG = 1e-2  # the printed forms must miss by at least this much
J = np.array([0.082, 0.0845, 0.1377])


def central(f, t, h=H):
    return (np.asarray(f(t + h)) - np.asarray(f(t - h))) / (2 * h)


def smooth(seed, n, scale=1.0):
    """A smooth vector function of t with its exact first and second derivatives."""
    r = np.random.default_rng(seed)
    A, w, ph = r.uniform(0.2, 1.0, n) * scale, r.uniform(0.5, 2.0, n), r.uniform(0, 6.3, n)
    f = lambda t, d=0: (A * w**d * np.sin(w * t + ph + d * math.pi / 2))
    return f


# -- ERRATA 1: e3 = q' - eta_bar2 (12), so that (18) holds ----------------------------------------------
@pytest.mark.parametrize("seed", range(3))
def test_errata1_e3_uses_filtered_eta2(seed):
    """(18) s3' = J^-1 (C + tau + tau_d) - eta_bar2' is the derivative of e3 = q' - eta_bar2.
    The printed e3 = q' - eta2' (an angular rate minus an angular acceleration) is not: its
    derivative carries eta_bar2'' instead of eta_bar2'."""
    q = smooth(seed, 3, 0.6)
    eb2 = smooth(seed + 10, 3, 0.8)
    tau_d = smooth(seed + 20, 3)
    for t in (0.3, 1.1, 2.6):
        # tau chosen so that the plant (2) produces exactly q(t)
        ddq = q(t, 2)
        tau = J * ddq - coriolis(q(t, 1), J) - tau_d(t)
        rhs18 = (coriolis(q(t, 1), J) + tau + tau_d(t)) / J - eb2(t, 1)
        corrected = central(lambda s: q(s, 1) - eb2(s), t)
        printed = central(lambda s: q(s, 1) - eb2(s, 1), t)
        assert np.allclose(corrected, rhs18, rtol=TOL, atol=TOL)
        assert np.max(np.abs(printed - rhs18)) > BIG


# -- ERRATA 2: (20), second line, has q' on the left ---------------------------------------------------
@pytest.mark.parametrize("seed", range(5))
def test_errata2_second_line_of_20_is_q_dot(seed):
    r = np.random.default_rng(seed)
    q, dq = r.uniform(-1.2, 1.2, 3), r.normal(size=3)
    eta2, eb2 = r.normal(size=3), r.normal(size=3)
    e3 = dq - eb2  # (12) with ERRATA 1
    rhs = e3 + eb2 - eta2 + eta2
    assert np.allclose(rhs, dq, atol=1e-12)
    assert np.max(np.abs(rhs - fm.transform(*q))) > BIG  # the printed left-hand side q_bar


# -- ERRATA 3: (17) and (23) need eta_bar1', not eta_bar1 -----------------------------------------------
@pytest.mark.parametrize("seed", range(3))
def test_errata3_s2_derivative_needs_eta_bar1_dot(seed):
    """s2 = q_bar - [eta_bar1; psi_d] - xi2 (12), (13): its derivative is (17) with
    [eta_bar1'; 0], not with the printed [eta_bar1; 0]."""
    q = smooth(seed, 3, 0.9)
    eb1 = smooth(seed + 1, 2, 0.7)
    xi2 = smooth(seed + 2, 3, 0.3)
    psi_d = 0.0
    s2 = lambda t: fm.transform(*q(t)) - np.append(eb1(t), psi_d) - xi2(t)
    for t in (0.4, 1.3, 2.2):
        Y2q = fm.upsilon2(q(t)[0], q(t)[1]) * q(t, 1)
        corrected = Y2q - np.append(eb1(t, 1), 0.0) - xi2(t, 1)
        printed = Y2q - np.append(eb1(t), 0.0) - xi2(t, 1)
        assert np.allclose(central(s2, t), corrected, rtol=TOL, atol=TOL)
        assert np.max(np.abs(central(s2, t) - printed)) > BIG


def _random_case(seed, **params):
    r = np.random.default_rng(seed)
    ctrl = ProposedController("c", guards="none", **params)
    x = r.normal(size=ctrl.n_states) * 0.3
    args = dict(l=r.uniform(3.0, 14.0), alpha=r.uniform(-1.2, 1.2), beta=r.uniform(-1.2, 1.2),
                v_i=r.normal(size=3), a_i=r.normal(size=3), psi_i=r.uniform(-0.5, 0.5), dpsi_i=r.normal(),
                ddpsi_i=r.normal(), p=r.normal(size=3) * 10, v=r.normal(size=3), q=r.uniform(-0.8, 0.8, 3),
                dq=r.normal(size=3))
    out, dx = proposed_eval(x, *args.values(), ctrl._c)
    return ctrl, x, args, out, dx


def _pieces(ctrl, x, a, out, dx):
    """Upsilon1, Upsilon2, Upsilon3, e2 and the controller's s1, s2, eta2, W2^T Phi2."""
    c = ctrl._c
    h = fm.formation_h(c.l_d, c.r_a, c.r_c)
    rho = fm.formation_rho(fm.formation_delta(a["l"], c.l_d, c.r_a), h, c.l_d, c.r_a, c.r_c)
    Y1 = fm.upsilon1(a["l"], a["alpha"], a["beta"], a["psi_i"], rho)
    phi, theta, psi = a["q"]
    Y2 = fm.upsilon2(phi, theta)
    Y3 = fm.upsilon3(out[6][2], math.tan(theta), psi)
    e2 = fm.transform(phi, theta, psi) - np.append(x[0:2], c.psi_d)
    W2Phi2 = dx[8:11] + c.k2 * x[8:11]  # from (14): xi2' = -k2 xi2 + W2^T Phi2
    return Y1, Y2, Y3, e2, out[3], out[4], out[8], W2Phi2


@pytest.mark.parametrize("seed", range(5))
def test_errata3_closed_loop_32_holds_only_with_eta_bar1_dot(seed):
    """With the controller's eta2 (23), (17) equals (32) for any q' only if (23) carries
    [eta_bar1'; 0] (eta1_ff='derivative'); the printed [eta_bar1; 0] leaves a residual."""
    for ff, ok in (("derivative", True), ("as_printed", False)):
        ctrl, x, a, out, dx = _random_case(seed, eta1_ff=ff)
        Y1, Y2, Y3, e2, s1, s2, eta2, W2Phi2 = _pieces(ctrl, x, a, out, dx)
        dq, eb2, k2 = a["dq"], x[2:5], ctrl._c.k2
        deb1 = np.append(dx[0:2], 0.0)  # eta_bar1' = gamma1 (eta1 - eta_bar1)
        s2dot_17 = Y2 * dq - deb1 - dx[8:11]
        s3 = dq - eb2
        f2 = Y2 * (eb2 - eta2)
        s2dot_32 = -k2 * s2 + Y2 * s3 - Y3.T @ Y1.T @ s1 - W2Phi2 + f2
        gap = np.max(np.abs(s2dot_17 - s2dot_32))
        if ok:
            assert gap < 1e-9
        else:
            assert gap > BIG


# -- ERRATA 4: Upsilon3^T Upsilon1^T s1 in (23), (32) --------------------------------------------------
@pytest.mark.parametrize("seed", range(10))
def test_errata4_cross_terms_of_34_cancel_only_with_transpose(seed):
    """In (34), s1^T Upsilon1 Upsilon3 s2 (from (31)) must cancel the s1-term of s2^T s2'.
    The s1-term of s2' is read off the controller's own eta2: Upsilon2 eta2 - (-k2 e2 + [eta_bar1'; 0])."""
    for form, ok in (("corrected", True), ("as_printed", False)):
        ctrl, x, a, out, dx = _random_case(seed, form=form)
        Y1, Y2, Y3, e2, s1, s2, eta2, _ = _pieces(ctrl, x, a, out, dx)
        coupling = Y2 * eta2 - (-ctrl._c.k2 * e2 + np.append(dx[0:2], 0.0))
        total = s1 @ (Y1 @ Y3 @ s2) + s2 @ coupling
        scale = abs(s1 @ (Y1 @ Y3 @ s2)) + abs(s2 @ coupling)
        if ok:
            assert abs(total) <= 1e-10 * max(1.0, scale)
        else:
            assert abs(total) > BIG * scale


def test_errata4_upsilon1_is_not_symmetric():
    """Why the two forms differ at all: Upsilon1 is not symmetric for generic states."""
    rho = fm.formation_rho(-0.3, 2.25, 6.0, 2.0, 15.0)
    Y1 = fm.upsilon1(7.0, 0.6, 0.4, 0.1, rho)
    assert np.max(np.abs(Y1 - Y1.T)) > BIG


# -- ERRATA 5: (29) carries psi_i'', as (16) --------------------------------------------------------------
def _s1_trajectory(seed):
    """A smooth leader/follower pair with a non-trivially yawing leader and an arbitrary xi1(t)."""
    pi_ = smooth(seed, 3, 1.5)
    pj_ = smooth(seed + 1, 3, 1.5)
    xi1 = smooth(seed + 2, 3, 0.4)
    base_i, base_j = np.array([4.0, -3.0, 3.5]), np.zeros(3)
    psi = lambda t, d=0: (0.3 + 0.8 * math.sin(1.7 * t) if d == 0 else
                          0.8 * 1.7 * math.cos(1.7 * t) if d == 1 else -0.8 * 1.7**2 * math.sin(1.7 * t))
    pi = lambda t, d=0: (base_i if d == 0 else 0.0) + pi_(t, d)
    pj = lambda t, d=0: (base_j if d == 0 else 0.0) + pj_(t, d)
    return pi, pj, psi, xi1


@pytest.mark.parametrize("seed", range(3))
def test_errata5_s1_derivative_carries_psi_ddot(seed):
    """s1 = E - xi1 with E = e1' + Lambda1 e1: its derivative is (16)/(29) with -[0, 0, psi_i''];
    the printed -[0, 0, psi_i'] of (29) misses by psi_i'' - psi_i' in the third entry."""
    pi, pj, psi, xi1 = _s1_trajectory(seed)
    L_D, A_D, B_D, R_A, R_C, Lam = 6.0, 0.6, 0.4, 2.0, 15.0, 1.5

    def parts(t):
        l, a, b = fm.relative_measurement(pi(t), psi(t), pj(t))
        h = fm.formation_h(L_D, R_A, R_C)
        rho = fm.formation_rho(fm.formation_delta(l, L_D, R_A), h, L_D, R_A, R_C)
        Y1 = fm.upsilon1(l, a, b, psi(t), rho)
        e1 = fm.unified_error(l, a, b, L_D, A_D, B_D, R_A, R_C)
        de1 = fm.error_rate(Y1, pi(t, 1), pj(t, 1), psi(t, 1))
        return Y1, e1, de1

    s1 = lambda t: (lambda Y1, e1, de1: de1 + Lam * e1 - xi1(t))(*parts(t))
    for t in (0.5, 1.4, 2.3):
        Y1, e1, de1 = parts(t)
        dY1 = central(lambda s: parts(s)[0], t)
        base = Y1 @ (pj(t, 2) - pi(t, 2)) + dY1 @ (pj(t, 1) - pi(t, 1)) + Lam * de1 - xi1(t, 1)
        corrected = base - np.array([0.0, 0.0, psi(t, 2)])
        printed = base - np.array([0.0, 0.0, psi(t, 1)])
        num = central(s1, t)
        assert np.allclose(num, corrected, rtol=1e-5, atol=1e-5)  # nested differences: looser
        assert abs(psi(t, 2) - psi(t, 1)) > BIG
        assert np.max(np.abs(num - printed)) > BIG


@pytest.mark.parametrize("seed", range(5))
def test_errata5_psi_ddot_cancels_with_26(seed):
    """The step from (29) to (31): with zeta of (26) (xi2 = 0), Upsilon1 (zeta - G - p_i'') - [0, 0, X]
    = -k1 E only for X = psi_i''."""
    ctrl, x, a, out, dx = _random_case(seed)
    x = x.copy()
    x[8:11] = 0.0  # xi2 = 0: isolate the psi term
    out, dx = proposed_eval(x, *a.values(), ctrl._c)
    c = ctrl._c
    h = fm.formation_h(c.l_d, c.r_a, c.r_c)
    rho = fm.formation_rho(fm.formation_delta(a["l"], c.l_d, c.r_a), h, c.l_d, c.r_a, c.r_c)
    Y1 = fm.upsilon1(a["l"], a["alpha"], a["beta"], a["psi_i"], rho)
    e1 = fm.unified_error(a["l"], a["alpha"], a["beta"], c.l_d, c.alpha_d, c.beta_d, c.r_a, c.r_c)
    E = fm.error_rate(Y1, a["v_i"], a["v"], a["dpsi_i"]) + c.Lambda1 * e1
    lhs = Y1 @ (out[6] - np.array([0, 0, c.g]) - a["a_i"])
    k1 = out[11]
    assert np.allclose(lhs - np.array([0, 0, a["ddpsi_i"]]), -k1 * E, atol=1e-9)
    if abs(a["ddpsi_i"] - a["dpsi_i"]) > BIG:
        assert np.max(np.abs(lhs - np.array([0, 0, a["dpsi_i"]]) + k1 * E)) > BIG


# -- ERRATA 7: Assumption 2's height condition is about alpha_d ----------------------------------------------
def desired_follower_height(z_i, l_d, alpha_d, beta_d, psi_i=0.0):
    """Height of the follower at the desired formation, from (5): z_j = z_i - l_d sin(alpha_d)."""
    return z_i - fm.relative_position(l_d, alpha_d, beta_d, psi_i)[2]


def test_errata7_desired_height_depends_on_alpha_not_beta():
    for beta_d in np.linspace(-math.pi / 2, math.pi / 2, 9):
        assert desired_follower_height(9.0, 6.0, math.pi / 3, beta_d) == pytest.approx(9.0 - 6.0 * math.sin(math.pi / 3))


def test_errata7_printed_condition_does_not_keep_the_follower_above_ground():
    """Counterexample to the printed z_i > l_d |sin beta_d| + r_a: alpha_d = pi/3, beta_d = 0,
    z_i = 3 m satisfies it (3 > 2) but puts the desired follower 2.2 m *below* the ground.
    The condition with |sin alpha_d| is exactly 'desired follower at least r_a above ground'
    for alpha_d > 0 (the follower below its leader)."""
    l_d, r_a, alpha_d, beta_d, z_i = 6.0, 2.0, math.pi / 3, 0.0, 3.0
    assert z_i > l_d * abs(math.sin(beta_d)) + r_a  # printed Assumption 2 holds ...
    assert desired_follower_height(z_i, l_d, alpha_d, beta_d) < 0.0  # ... yet the follower is underground
    assert not z_i > l_d * abs(math.sin(alpha_d)) + r_a  # the corrected condition rejects this case
    for z in np.linspace(0.0, 20.0, 81):  # corrected condition <=> desired clearance > r_a
        assert (z > l_d * abs(math.sin(alpha_d)) + r_a) == (desired_follower_height(z, l_d, alpha_d, beta_d) > r_a)


def test_errata7_section_iv_a_values():
    """In IV-A |alpha_d| = |beta_d| = pi/3, so both forms give the same number and the typo is
    invisible there; the binding quantity is the alpha one: the ground clearance of follower 1
    (alpha_d = +pi/3, below the leader) minus r_a equals z_i - l_d sin(alpha_d) - r_a at every t,
    and its minimum over the run is 9 - 5.196 - 2 = 1.80 m > 0, i.e. Assumption 2 holds."""
    leader = LeaderIVA("leader")
    ts = np.linspace(0.0, 20.0, 2001)
    z_i = np.array([leader.output(t, None, (), leader.p)[0][2] for t in ts])
    l_d, r_a = 6.0, 2.0
    margin_alpha = z_i - l_d * abs(math.sin(math.pi / 3)) - r_a
    clearance_r1 = np.array([desired_follower_height(z, l_d, math.pi / 3, math.pi / 3) for z in z_i]) - r_a
    assert np.allclose(clearance_r1, margin_alpha, atol=1e-12)
    assert margin_alpha.min() == pytest.approx(9.0 - 6.0 * math.sin(math.pi / 3) - 2.0, abs=1e-6)
    assert margin_alpha.min() > 0.0
    # follower 2 (alpha_d = -pi/3) is above the leader: its clearance is never the binding one
    clearance_r2 = np.array([desired_follower_height(z, l_d, -math.pi / 3, -math.pi / 3) for z in z_i]) - r_a
    assert np.all(clearance_r2 > clearance_r1)


# -- ERRATA 8: Table 1's k1 is k-bar_1 of (28) --------------------------------------------------------------
@pytest.mark.parametrize("k1_bar", [3.0, 5.0, 7.0])
def test_errata8_table1_k1_is_k1_bar(k1_bar):
    """The block parameter of Table 1's gain is ``k1_bar``; away from the singular set of (28)
    the gain used is k1 = k1_bar."""
    ctrl, x, a, out, dx = _random_case(0, k1_bar=k1_bar)
    assert out[11] == k1_bar

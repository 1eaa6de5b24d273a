"""The proposed controller of Section III: state transformation + modified command-filtered
backstepping with RBF-network compensating signals (equations (8)-(28)).

Structure: ``proposed_kernel`` is one pure function of (x, inputs, constants) writing every
output and dx/dt, written in plain float math (matrices entry by entry) so that numba compiles
it unchanged (the compiled fast path, ``quadform.compiled``) and Python and numba give the same
bits; ``proposed_eval`` returns its values as a tuple; ``ProposedController`` is the block around
it. Order of the computation (one
evaluation, equation numbers of the paper):

1. e1 (12) from the measured l, alpha, beta; rho, Upsilon1, Upsilon1^-1 (10);
   e1' = Upsilon1 (p_j' - p_i') - [0, 0, psi_i']; E = e1' + Lambda1 e1; s1 = E - xi1 (13).
2. k1 from the singularity rule (28), implemented as written (exact floating-point equality).
3. zeta3 = g + z_i'' - k1 (rho E11 sin a + l E12 cos a) (Remark 5; the third row of Upsilon3 is
   zero so this is the third row of (26)). Guards (off = the paper): ``accel_max`` scales the
   feedback part a_fb = -Upsilon1^-1 (k1 E - [0, 0, psi_i'']) of (26) so that
   |G + p_i'' + a_fb| <= accel_max; ``zeta3_min`` floors zeta3.
4. Upsilon3(zeta3), then zeta1, zeta2 from (26).
5. eta1 (21)-(22); guard ``max_tilt_deg`` on the tilt it commands.
6. F (24) = m zeta3 sqrt(1 + phi_bar^2) sqrt(1 + theta_bar^2) (unsaturated command).
7. e2 = q_bar - [eta_bar1; psi_d] (12); s2 = e2 - xi2 (13); eta_bar1' = gamma1 (eta1 - eta_bar1).
8. eta2 (23) = Upsilon2^-1 (-k2 e2 + [eta_bar1'; 0] - Upsilon3^T Upsilon1^T s1)
   (ERRATA 3: eta_bar1' not eta_bar1 -- ``eta1_ff``; ERRATA 4: Upsilon1^T -- ``form``);
   guard ``max_rate`` on each entry.
9. e3 = s3 = q' - eta_bar2 (ERRATA 1); eta_bar2' = gamma2 (eta2 - eta_bar2).
10. tau (25) = -k3 e3 - W3^T Phi3(chi3) - Upsilon2^T s2, with chi3 = [q', eta_bar2', s3, tau0]
    where tau0 = tau without the network term (``chi3_tau``) -- avoids the algebraic loop.
11. Phi1(chi1), Phi2(chi2); xi_n' (14); W_n' (15), (27).

See CONTROLLER_NOTES.md for every choice and the figures obtained.
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from quadform import Block, Param
from quadform.errors import ParamError, SimulationError
from quadform.kernel import Kernel, jitable

from .formation import formation_delta, formation_h, formation_rho, unified_error_terms

HALF_PI = 0.5 * math.pi

#: sizes of the RBF inputs chi1 (15), chi2 (15), chi3 (27) (chi3 without tau: 9)
CHI1_DIM = 27
CHI2_DIM = 9
CHI3_DIM = 12

# integer codes of the string options (numba-friendly)
RBF_RAW, RBF_SQUASHED = 0, 1
CHI3_NO_NN, CHI3_OMIT = 0, 1
GUARD_ZETA3, GUARD_TILT, GUARD_ACCEL, GUARD_RATE = 1, 2, 4, 8  # bits of the guard_bits output
GUARD_GOVERNOR = 16  # the thrust governor (option thrust_governor: scale) acts

#: constants passed to ``proposed_eval`` (floats, ints, arrays only)
Consts = namedtuple("Consts", [
    "k1_bar", "k2", "k3", "gamma1", "gamma2", "Lambda1", "Gamma1", "Gamma2", "Gamma3",
    "sigma1", "sigma2", "sigma3", "N", "width", "m", "g", "l_d", "alpha_d", "beta_d", "r_a", "r_c",
    "psi_d", "rbf_input", "C1", "C2", "C3", "chi3_tau", "cross_transpose", "ff_derivative",
    "zeta3_min", "tan_tilt_max", "accel_max", "rate_max", "work", "range_clip", "gov_F",
])

#: where the engine locates the crossings of r_a and r_c (quadform.events): outside the range the
#: controller runs on l clipped this fraction of (r_c - r_a) inside it -- values that only stages
#: past a located crossing see, never the accepted trajectory -- and ``handle_event`` raises the
#: range error at the located time
RANGE_CLIP = 1e-9


def state_layout(N: int) -> list[str]:
    """Names of the continuous states, in order."""
    names = ["eta_bar1_1", "eta_bar1_2", "eta_bar2_1", "eta_bar2_2", "eta_bar2_3",
             "xi1_1", "xi1_2", "xi1_3", "xi2_1", "xi2_2", "xi2_3"]
    for n in (1, 2, 3):
        names += [f"W{n}_{h + 1}_{c + 1}" for h in range(N) for c in range(3)]
    return names


def rbf(chi: np.ndarray, C: np.ndarray, width: float, mode: int) -> np.ndarray:
    """Gaussian vector Phi of (7): Phi_h = exp(-|chi - c_h|^2 / (2 width^2)).

    mode RBF_RAW: literally (7) on the unscaled chi. mode RBF_SQUASHED: (7) applied to the
    bounded input tanh(chi) / sqrt(dim chi) (centres scaled alike), i.e.
    Phi_h = exp(-|tanh(chi) - c_h|^2 / (2 width^2 dim chi)) -- see ``ProposedController``.
    """
    out = np.empty(C.shape[0])
    rbf_into(chi, C, width, mode, out)
    return out


@jitable
def rbf_into(chi, C, width, mode, out):
    """``rbf`` written into ``out`` (loops and ``math`` only: the same bits in Python and numba)."""
    n = chi.shape[0]
    for h in range(C.shape[0]):
        acc = 0.0
        if mode == RBF_SQUASHED:
            for i in range(n):
                d = math.tanh(chi[i]) - C[h, i]
                acc += d * d
            out[h] = math.exp(-acc / (2.0 * width * width * n))
        else:
            for i in range(n):
                d = chi[i] - C[h, i]
                acc += d * d
            out[h] = math.exp(-acc / (2.0 * width * width))


@jitable
def limit_tilt(a: float, b: float, tan_max: float) -> tuple[float, float, bool]:
    """Scale (phi_bar, theta_bar) = (a, b) along its direction so that the tilt
    arccos(cos phi cos theta) = arccos(1/sqrt((1+a^2)(1+b^2))) is at most atan(tan_max)."""
    S = 1.0 + tan_max * tan_max  # sec^2 of the maximum tilt
    if (1.0 + a * a) * (1.0 + b * b) <= S:
        return a, b, False
    A = a * a + b * b
    B = a * a * b * b
    if B == 0.0:
        lam2 = (S - 1.0) / A
    else:  # B lam^4 + A lam^2 + 1 - S = 0
        lam2 = (-A + math.sqrt(A * A + 4.0 * B * (S - 1.0))) / (2.0 * B)
    lam = math.sqrt(lam2)
    return a * lam, b * lam, True


#: status of ``proposed_kernel`` outside the controller's domain
STATUS_RANGE, STATUS_ATTITUDE = 1, 2


@jitable
def proposed_kernel(t, x, l, alpha, beta, v_leader, a_leader, psi_leader, dpsi_leader, ddpsi_leader, p, v, q, dq, P,
                    F, tau, e1, s1, s2, s3, zeta, eta1, eta2, guard_active, guard_bits, k1, dx):
    """One evaluation of the controller (the steps of the module docstring), fused kernel.

    Writes every output and dx/dt; returns STATUS_RANGE outside r_a < l < r_c, STATUS_ATTITUDE
    for |phi| or |theta| >= 90 deg (nothing written then), else 0. Matrices are written entry by
    entry and the RBF vectors with loops, so that numba allocates only the network inputs and
    Python and numba give the same bits. ``P`` is the ``Consts`` of the block; arguments are named
    after the block's ports (``quadform.kernel``), i the leader as in the paper.
    """
    if not (P.r_a < l < P.r_c):
        if P.range_clip <= 0.0:
            return STATUS_RANGE
        w = P.range_clip * (P.r_c - P.r_a)  # located crossings: see RANGE_CLIP
        l = min(max(l, P.r_a + w), P.r_c - w)
    if not (abs(q[0]) < HALF_PI and abs(q[1]) < HALF_PI):
        return STATUS_ATTITUDE
    N = P.N
    o1, o2, o3 = 11, 11 + 3 * N, 11 + 6 * N  # W1, W2, W3 (N x 3 each, row-major) in x
    n3 = P.C3.shape[1]
    # scratch (P.work, allocated once with the block: no allocation per evaluation): Upsilon1,
    # p_j' - p_i', e1' (15), then the networks' inputs and outputs
    work = P.work
    eb10, eb11 = x[0], x[1]  # eta_bar1
    phi, theta, psi = q[0], q[1], q[2]

    # 1. unified error (12), rho, Upsilon1 (under (18)), e1' = Upsilon1 (p_j' - p_i') - [0, 0, psi_i'],
    #    E = e1' + Lambda1 e1, s1 = E - xi1 (13)
    h = formation_h(P.l_d, P.r_a, P.r_c)
    delta = formation_delta(l, P.l_d, P.r_a)
    rho = formation_rho(delta, h, P.l_d, P.r_a, P.r_c)
    e11, e12, e13 = unified_error_terms(l, alpha, beta, P.l_d, P.alpha_d, P.beta_d, P.r_a, P.r_c)
    sa, ca = math.sin(alpha), math.cos(alpha)
    ang = psi_leader - beta
    cg, sg = math.cos(ang), math.sin(ang)
    Y00, Y01, Y02 = ca * cg / rho, ca * sg / rho, sa / rho  # Upsilon1; Y22 = 0
    Y10, Y11, Y12 = -sa * cg / l, -sa * sg / l, ca / l
    Y20, Y21 = sg / (l * ca), -cg / (l * ca)
    # e1' by a matrix product (BLAS in numpy and in numba alike): the singularity rule (28) is an
    # exact equality, and tests/test_formation.py reaches it with these bits
    Y1 = work[0:9].reshape((3, 3))
    Y1[0, 0], Y1[0, 1], Y1[0, 2] = Y00, Y01, Y02
    Y1[1, 0], Y1[1, 1], Y1[1, 2] = Y10, Y11, Y12
    Y1[2, 0], Y1[2, 1], Y1[2, 2] = Y20, Y21, 0.0
    w = work[9:12]
    for i in range(3):
        w[i] = v[i] - v_leader[i]
    de1 = work[12:15]
    np.dot(Y1, w, de1)
    de10, de11, de12 = de1[0], de1[1], de1[2] - dpsi_leader
    E0 = de10 + P.Lambda1[0] * e11
    E1 = de11 + P.Lambda1[1] * e12
    E2 = de12 + P.Lambda1[2] * e13
    s10, s11, s12 = E0 - x[5], E1 - x[6], E2 - x[7]

    # 2. singularity rule (28), as written
    D = rho * E0 * sa + l * E1 * ca
    k1_used = P.k1_bar
    if D != 0.0 and P.k1_bar == (P.g + a_leader[2]) / D:
        k1_used = P.k1_bar + 1.0
    guard = 0

    # 3.-4. (26): zeta = G + p_i'' + a_fb - Upsilon3 xi2, a_fb = -Upsilon1^-1 (k1 E - [0, 0, psi_i''])
    #    with Upsilon1^-1 of (10) (columns rho u_l, l u_alpha, l cos(a) u_beta)
    q0, q1, q2 = k1_used * E0, k1_used * E1, k1_used * E2 - ddpsi_leader
    r0 = (rho * ca * cg) * q0 + (-l * sa * cg) * q1 + (l * ca * sg) * q2
    r1 = (rho * ca * sg) * q0 + (-l * sa * sg) * q1 + (-l * ca * cg) * q2
    r2 = (rho * sa) * q0 + (l * ca) * q1  # = k1 D (Remark 5)
    b0, b1, b2 = a_leader[0], a_leader[1], P.g + a_leader[2]
    lam = 1.0
    if P.accel_max < math.inf:
        # guard: scale a_fb so that |G + p_i'' + lam a_fb| <= accel_max (the specific thrust
        # demanded before the xi2 term); lam = 0 if the feedforward alone exceeds it
        n2 = (b0 - r0) * (b0 - r0) + (b1 - r1) * (b1 - r1) + (b2 - r2) * (b2 - r2)
        if n2 > P.accel_max * P.accel_max:
            aa = r0 * r0 + r1 * r1 + r2 * r2
            ab = -(r0 * b0 + r1 * b1 + r2 * b2)
            bb = b0 * b0 + b1 * b1 + b2 * b2 - P.accel_max * P.accel_max
            disc = ab * ab - aa * bb
            lam = 0.0 if (bb >= 0.0 or disc < 0.0) else (-ab + math.sqrt(disc)) / aa
            guard |= GUARD_ACCEL
    z3max = math.inf
    if P.gov_F > 0.0:
        # option thrust_governor = scale (saturation-aware, off by default): scale a_fb further so
        # that |G + p_i'' + lam a_fb| <= F_gov/m and the thrust (24) at the current attitude,
        # m zeta3 sqrt(1 + phi_bar^2) sqrt(1 + theta_bar^2), stays <= F_gov (zeta3 capped at
        # z3max where even the feedforward alone would exceed it)
        lam0 = lam
        am = P.gov_F / P.m
        n2 = (b0 - lam * r0) * (b0 - lam * r0) + (b1 - lam * r1) * (b1 - lam * r1) + (b2 - lam * r2) * (b2 - lam * r2)
        if n2 > am * am:
            aa = r0 * r0 + r1 * r1 + r2 * r2
            ab = -(r0 * b0 + r1 * b1 + r2 * b2)
            bb = b0 * b0 + b1 * b1 + b2 * b2 - am * am
            disc = ab * ab - aa * bb
            lam = 0.0 if (bb >= 0.0 or disc < 0.0) else min(lam, (-ab + math.sqrt(disc)) / aa)
        tp, tt = math.tan(q[0]), math.tan(q[1])
        z3max = am / (math.sqrt(1.0 + tp * tp) * math.sqrt(1.0 + tt * tt)) * (1.0 - 1e-12)  # F < F_gov despite rounding
        if b2 - lam * r2 > z3max:
            lam = 0.0 if (r2 >= 0.0 or b2 >= z3max) else min(lam, (b2 - z3max) / r2)
        if lam != lam0:
            guard |= GUARD_GOVERNOR
    # zeta3 first (Remark 5: third row of (26), Upsilon3 has a zero third row)
    zeta3 = b2 - lam * r2
    if zeta3 < P.zeta3_min:
        zeta3 = P.zeta3_min
        guard |= GUARD_ZETA3
    if zeta3 > z3max:  # the governor's cap wins over the zeta3 floor: F (24) <= F_gov
        zeta3 = z3max
        guard |= GUARD_GOVERNOR
    # then Upsilon3(zeta3) = [[z3 st sp, z3 cp, 0], [-z3 st cp, z3 sp, 0], [0, 0, 0]], then zeta1, zeta2
    phib, thb = math.tan(phi), math.tan(theta)
    st = math.sqrt(1.0 + thb * thb)
    sp, cp = math.sin(psi), math.cos(psi)
    U00, U01 = zeta3 * st * sp, zeta3 * cp
    U10, U11 = -zeta3 * st * cp, zeta3 * sp
    zeta1 = b0 - lam * r0 - (U00 * x[8] + U01 * x[9])
    zeta2 = b1 - lam * r1 - (U10 * x[8] + U11 * x[9])

    # 5. virtual attitude (21)-(22); guard
    eta11 = (zeta1 * sp - zeta2 * cp) / (zeta3 * st)
    eta12 = (zeta1 * cp + zeta2 * sp) / zeta3
    if P.tan_tilt_max > 0.0:
        eta11, eta12, hit = limit_tilt(eta11, eta12, P.tan_tilt_max)
        if hit:
            guard |= GUARD_TILT

    # 6. thrust (24)
    thrust = P.m * zeta3 * math.sqrt(1.0 + phib * phib) * st

    # 7. e2, s2 (12), (13); filter 1
    e20, e21, e22 = phib - eb10, thb - eb11, psi - P.psi_d
    s20, s21, s22 = e20 - x[8], e21 - x[9], e22 - x[10]
    deb10, deb11 = P.gamma1 * (eta11 - eb10), P.gamma1 * (eta12 - eb11)

    # 8. eta2 (23) = Upsilon2^-1 (-k2 e2 + [ff; 0] - Upsilon3^T Upsilon1^T s1), Upsilon2 = diag(Y2)
    cph, cth = math.cos(phi), math.cos(theta)
    Y2_0, Y2_1 = 1.0 / (cph * cph), 1.0 / (cth * cth)  # Y2_2 = 1 (squares as products: x**2 is pow in Python)
    if P.cross_transpose:  # Upsilon1^T s1 (ERRATA 4)
        y0 = Y00 * s10 + Y10 * s11 + Y20 * s12
        y1 = Y01 * s10 + Y11 * s11 + Y21 * s12
    else:  # Upsilon1 s1, as printed
        y0 = Y00 * s10 + Y01 * s11 + Y02 * s12
        y1 = Y10 * s10 + Y11 * s11 + Y12 * s12
    cross0, cross1 = U00 * y0 + U10 * y1, U01 * y0 + U11 * y1  # Upsilon3^T y (third entry 0)
    ff0, ff1 = (deb10, deb11) if P.ff_derivative else (eb10, eb11)
    eta20 = (-P.k2 * e20 - cross0) / Y2_0 + ff0 / Y2_0
    eta21 = (-P.k2 * e21 - cross1) / Y2_1 + ff1 / Y2_1
    eta22 = -P.k2 * e22 - 0.0
    if P.rate_max < math.inf:
        if eta20 > P.rate_max or eta20 < -P.rate_max or eta21 > P.rate_max or eta21 < -P.rate_max \
                or eta22 > P.rate_max or eta22 < -P.rate_max:
            guard |= GUARD_RATE
        eta20 = P.rate_max if eta20 > P.rate_max else (-P.rate_max if eta20 < -P.rate_max else eta20)
        eta21 = P.rate_max if eta21 > P.rate_max else (-P.rate_max if eta21 < -P.rate_max else eta21)
        eta22 = P.rate_max if eta22 > P.rate_max else (-P.rate_max if eta22 < -P.rate_max else eta22)

    # 9. e3 = s3 = q' - eta_bar2 (12), (13) with ERRATA 1; filter 2
    s30, s31, s32 = dq[0] - x[2], dq[1] - x[3], dq[2] - x[4]
    deb20, deb21, deb22 = P.gamma2 * (eta20 - x[2]), P.gamma2 * (eta21 - x[3]), P.gamma2 * (eta22 - x[4])

    # 10. torque (25): tau = tau0 - W3^T Phi3(chi3), tau0 = -k3 e3 - Upsilon2^T s2
    t0, t1, t2 = -P.k3 * s30 - Y2_0 * s20, -P.k3 * s31 - Y2_1 * s21, -P.k3 * s32 - s22
    # network inputs and outputs (in the work array): chi1 (27), chi2 (9), chi3 (12 or 9), Phi1..3 (N each)
    buf = work[15:]
    chi1 = buf[0:CHI1_DIM]
    chi2 = buf[CHI1_DIM:CHI1_DIM + CHI2_DIM]
    chi3 = buf[CHI1_DIM + CHI2_DIM:CHI1_DIM + CHI2_DIM + n3]  # [q', eta_bar2', s3(, tau0)]
    o = CHI1_DIM + CHI2_DIM + n3
    Phi1, Phi2, Phi3 = buf[o:o + N], buf[o + N:o + 2 * N], buf[o + 2 * N:o + 3 * N]
    chi3[0], chi3[1], chi3[2] = dq[0], dq[1], dq[2]
    chi3[3], chi3[4], chi3[5] = deb20, deb21, deb22
    chi3[6], chi3[7], chi3[8] = s30, s31, s32
    if P.chi3_tau != CHI3_OMIT:
        chi3[9], chi3[10], chi3[11] = t0, t1, t2
    rbf_into(chi3, P.C3, P.width, P.rbf_input, Phi3)
    tau0, tau1, tau2 = t0, t1, t2
    for k in range(N):
        tau0 -= x[o3 + 3 * k] * Phi3[k]
        tau1 -= x[o3 + 3 * k + 1] * Phi3[k]
        tau2 -= x[o3 + 3 * k + 2] * Phi3[k]

    # 11. networks 1, 2: chi1 (15), chi2 (15); xi_n' (14); W_n' (15), (27)
    chi1[0], chi1[1], chi1[2], chi1[3] = l, rho, alpha, beta
    chi1[4], chi1[5], chi1[6] = phib, thb, psi
    chi1[7], chi1[8], chi1[9] = p[0], p[1], p[2]
    chi1[10], chi1[11], chi1[12] = v[0], v[1], v[2]
    chi1[13], chi1[14], chi1[15], chi1[16] = eta11, eta12, eb10, eb11
    chi1[17], chi1[18], chi1[19] = de10, de11, de12
    chi1[20], chi1[21], chi1[22] = s10, s11, s12
    chi1[23], chi1[24], chi1[25], chi1[26] = psi, psi_leader, dpsi_leader, thrust
    # chi2 = [q, eta2, eta_bar2]
    chi2[0], chi2[1], chi2[2] = phi, theta, psi
    chi2[3], chi2[4], chi2[5] = eta20, eta21, eta22
    chi2[6], chi2[7], chi2[8] = x[2], x[3], x[4]
    rbf_into(chi1, P.C1, P.width, P.rbf_input, Phi1)
    rbf_into(chi2, P.C2, P.width, P.rbf_input, Phi2)

    dx[0], dx[1] = deb10, deb11
    dx[2], dx[3], dx[4] = deb20, deb21, deb22
    s1t = (s10, s11, s12)
    s2t = (s20, s21, s22)
    s3t = (s30, s31, s32)
    for j in range(3):
        wp1 = 0.0
        wp2 = 0.0
        for k in range(N):
            wp1 += x[o1 + 3 * k + j] * Phi1[k]
            wp2 += x[o2 + 3 * k + j] * Phi2[k]
        dx[5 + j] = -k1_used * x[5 + j] + wp1  # (14), n = 1
        dx[8 + j] = -P.k2 * x[8 + j] + wp2  # (14), n = 2
        for k in range(N):  # (15), (27): W_n' = Gamma_n (Phi_n s_n^T - sigma_n W_n)
            dx[o1 + 3 * k + j] = P.Gamma1 * (Phi1[k] * s1t[j] - P.sigma1 * x[o1 + 3 * k + j])
            dx[o2 + 3 * k + j] = P.Gamma2 * (Phi2[k] * s2t[j] - P.sigma2 * x[o2 + 3 * k + j])
            dx[o3 + 3 * k + j] = P.Gamma3 * (Phi3[k] * s3t[j] - P.sigma3 * x[o3 + 3 * k + j])

    F[0] = thrust
    tau[0], tau[1], tau[2] = tau0, tau1, tau2
    e1[0], e1[1], e1[2] = e11, e12, e13
    s1[0], s1[1], s1[2] = s10, s11, s12
    s2[0], s2[1], s2[2] = s20, s21, s22
    s3[0], s3[1], s3[2] = s30, s31, s32
    zeta[0], zeta[1], zeta[2] = zeta1, zeta2, zeta3
    eta1[0], eta1[1] = eta11, eta12
    eta2[0], eta2[1], eta2[2] = eta20, eta21, eta22
    guard_active[0] = 1.0 if guard else 0.0
    guard_bits[0] = float(guard)
    k1[0] = k1_used
    return 0


#: sizes of the outputs of ``proposed_kernel`` (F, tau, e1, s1, s2, s3, zeta, eta1, eta2, guard_active, guard_bits, k1)
OUTPUT_SIZES = (1, 3, 3, 3, 3, 3, 3, 2, 3, 1, 1, 1)


@jitable
def proposed_indicators(t, x, l, alpha, beta, v_leader, a_leader, psi_leader, dpsi_leader, ddpsi_leader, p, v, q, dq, P, z):
    """Zero-crossing functions (quadform.events) of the controller's domain: l - r_a, r_c - l."""
    z[0] = l - P.r_a
    z[1] = P.r_c - l
    return 0


def proposed_eval(x, l, alpha, beta, v_i, a_i, psi_i, dpsi_i, ddpsi_i, p, v, q, dq, c):
    """One evaluation of the controller: returns (outputs tuple, dx).

    outputs = (F, tau, e1, s1, s2, s3, zeta, eta1, eta2, guard_active, guard_bits, k1). Pure
    (``proposed_kernel`` with fresh arrays). Raises ValueError outside the domain of the
    controller (r_a < l < r_c, |phi|, |theta| < 90 deg).
    """
    ys = [np.empty(n) for n in OUTPUT_SIZES]
    dx = np.empty(x.shape[0])
    f = np.asarray
    status = proposed_kernel(0.0, x, float(l), float(alpha), float(beta), f(v_i, dtype=float), f(a_i, dtype=float),
                             float(psi_i), float(dpsi_i), float(ddpsi_i), f(p, dtype=float), f(v, dtype=float),
                             f(q, dtype=float), f(dq, dtype=float), c, *ys, dx)
    if status:
        raise ValueError(f"proposed_eval: outside the domain of the controller (status {status})")
    return tuple(y[0] if y.shape[0] == 1 else y for y in ys), dx


# Defaults of the guards under guards="paper_safe" (Section IV values: F_m = 20 N, F_M = 100 N,
# m = 4.34 kg, g = 9.8 m/s^2). None is active in the steady state of Section IV-A.
#: floor on zeta3: the vertical specific thrust F_m/m that the minimum thrust delivers
ZETA3_MIN_DEFAULT = 20.0 / 4.34
#: bound on the specific thrust demanded by (26): 2 g - F_m/m, i.e. never demand more upward
#: acceleration (zeta3 - g) than the thrust floor allows to brake (g - F_m/m)
ACCEL_MAX_DEFAULT = 2.0 * 9.8 - 20.0 / 4.34
#: limit on the tilt commanded by eta1 (Fig. 5 of the paper shows Euler angles up to ~60 deg)
MAX_TILT_DEFAULT = 60.0
#: limit on each commanded Euler rate eta2 (one revolution per second)
MAX_RATE_DEFAULT = 2.0 * math.pi

GUARD_NAMES = (("zeta3_min", GUARD_ZETA3), ("max_tilt_deg", GUARD_TILT), ("accel_max", GUARD_ACCEL),
               ("max_rate", GUARD_RATE))


class ProposedController(Block):
    """Section III controller of follower j: thrust F (24) and torque tau (25).

    Inputs: the follower's measurement of its leader l, alpha, beta (from a ``formation_sensor``,
    (4)); the leader's transmitted velocity, acceleration, yaw and yaw derivatives; the own
    state p, v, q, q'. e1 (12) and e1' = Upsilon1 (p_j' - p_i') - [0, 0, psi_i'] are recomputed
    here from l, alpha, beta with this block's own l_d, alpha_d, beta_d, r_a, r_c (a few flops;
    the square roots and atan2 of (4) are not repeated), so that the controller never depends on
    the sensor's parameters. Outside r_a < l < r_c or for |phi|, |theta| >= 90 deg the controller
    does not exist and raises ``SimulationError`` naming the block.

    Choices where the paper is silent or ambiguous (see CONTROLLER_NOTES.md):

    * ``rbf_input`` (7), (15), (27): ``"raw"`` (default) is (7) literally on the unscaled chi_n.
      With N = 3 and width 1, chi1 (27 entries, among them F ~ 40 N, p and l) puts every
      Gaussian of network 1 at exactly 0 (underflow), so xi1 = 0 and W_hat1 = 0 throughout;
      chi2 (angles, rates) and chi3 (rates, torques) are small, so networks 2 and 3 do adapt
      (max Phi ~ 0.98 and ~ 0.2 in Section IV-A). ``"squashed"`` applies (7) to
      tanh(chi)/sqrt(dim chi) (centres likewise), which keeps every Phi in [exp(-2/width^2), 1]
      for centres in [-1, 1], so all three networks adapt.
    * ``rbf_spread``: centre c_h = s_h [1, ..., 1] with s_h = linspace(-spread, spread, N).
    * ``chi3_tau`` (27): chi3 contains tau, which contains W3^T Phi3(chi3); ``"no_nn"`` uses
      tau0 = -k3 e3 - Upsilon2^T s2 (tau without the network term), ``"omit"`` drops tau.
      eta2' in chi3 (and in f3 (33)) is taken as the filter derivative eta_bar2'.
      p_bar in chi1 (15) is read as p_j.
    * ``filter_init``: ``"virtual"`` starts eta_bar1 = eta1(0), then eta_bar2 = eta2(0) (in
      ``initialize``); ``"zero"`` starts them at 0. xi(0) = 0 as (14); W_hat(0) = ``W0``.
    * (14) for n = 1 uses the k1 of (28). Lambda1, Gamma_n are diagonal (Section IV).
    * ``form`` (ERRATA 4) and ``eta1_ff`` (ERRATA 3) select the corrected or the printed (23).
    * ``guards``: ``"none"`` = the paper as written (only (28)); ``"paper_safe"`` enables
      ``zeta3_min`` (floor on zeta3), ``accel_max`` (bound on the specific thrust demanded by
      (26), by scaling its feedback part), ``max_tilt_deg`` (tilt commanded by eta1) and
      ``max_rate`` (each commanded Euler rate eta2); a value <= 0 disables that guard. Which
      one acts is reported in ``guard_bits`` (1 zeta3_min, 2 tilt, 4 accel, 8 rate).
    * ``thrust_governor`` (not the paper; default ``"off"``): ``"scale"`` is the saturation-aware
      variant of the fair safety study (``blocks/safety.py``): the feedback part of (26) is scaled
      (lam in [0, 1], after ``accel_max``) so that |G + p_i'' + lam a_fb| <= governor_F_max/m and
      the thrust (24) at the current attitude stays <= governor_F_max (guard bit 16), with or
      without ``guards``; where the feedforward alone exceeds it, zeta3 is capped (the cap wins over
      ``zeta3_min``), so that F (24) <= governor_F_max always.
    """

    type_name = "proposed"
    events_at_start = True  # a follower outside (r_a, r_c) at t_start violates from the start
    summary = "proposed state-transformation controller (Section III), F (24) and tau (25)"
    params = (
        Param("k1_bar", "float", 3.0, "k-bar_1 of (28) (Table 1's k1, ERRATA 8); > 1/2", unit="1/s", positive=True),
        Param("k2", "float", 3.0, "k2 of (14), (23)", unit="1/s", positive=True),
        Param("k3", "float", 2.0, "k3 of (25) (torque per rad/s of e3)", unit="N*m*s", positive=True),
        Param("gamma1", "float", 100.0, "command filter gain gamma_1 (eta_bar1' = gamma1 (eta1 - eta_bar1))", unit="1/s", positive=True),
        Param("gamma2", "float", 100.0, "command filter gain gamma_2", unit="1/s", positive=True),
        Param("Lambda1", "vector", [1.5, 1.5, 1.5], "diagonal of Lambda1 in E = e1' + Lambda1 e1 (13)", unit="1/s", shape=(3,), positive=True, broadcast=True),
        Param("Gamma1", "float", 3.0, "adaptation rate: Gamma_1 = Gamma1 * I_N of (15)", unit="1/s", positive=True),
        Param("Gamma2", "float", 3.0, "adaptation rate: Gamma_2 = Gamma2 * I_N of (15)", unit="1/s", positive=True),
        Param("Gamma3", "float", 3.0, "adaptation rate: Gamma_3 = Gamma3 * I_N of (27)", unit="1/s", positive=True),
        Param("sigma1", "float", 0.1, "leakage sigma_1 of (15)", unit="1", positive=True),
        Param("sigma2", "float", 0.1, "leakage sigma_2 of (15)", unit="1", positive=True),
        Param("sigma3", "float", 0.1, "leakage sigma_3 of (27)", unit="1", positive=True),
        Param("N", "int", 3, "hidden nodes per RBF network", unit="1", low=1),
        Param("width", "float", 1.0, "Gaussian width zeta_{n,h} of (7) (in the units of chi, taken as numbers)", unit="1", positive=True),
        Param("rbf_input", "str", "raw", "raw: (7) on the unscaled chi (literal; Phi1 = 0); squashed: (7) on tanh(chi)/sqrt(dim chi)",
              choices=("raw", "squashed")),
        Param("rbf_spread", "float", 1.0, "centres c_h = s_h [1..1], s_h = linspace(-spread, spread, N)", unit="1", low=0.0),
        Param("chi3_tau", "str", "no_nn", "tau inside chi3 (27): no_nn = tau without W3^T Phi3; omit = leave it out",
              choices=("no_nn", "omit")),
        Param("filter_init", "str", "virtual", "eta_bar(0): virtual = eta(0) (via initialize), zero = 0", choices=("virtual", "zero")),
        Param("W0", "float", 0.0, "initial value of every entry of W_hat_1..3 (xi(0) = 0 as (14)); W_hat_n in the units of the term it compensates", unit="mixed"),
        Param("form", "str", "corrected", "(23)/(32): corrected = Upsilon3^T Upsilon1^T s1 (ERRATA 4), as_printed = Upsilon3^T Upsilon1 s1",
              choices=("corrected", "as_printed")),
        Param("eta1_ff", "str", "derivative", "(23): derivative = [eta_bar1'; 0] (ERRATA 3), as_printed = [eta_bar1; 0]",
              choices=("derivative", "as_printed")),
        Param("guards", "str", "paper_safe", "none = the paper as written (rule (28) only); paper_safe = the guards below",
              choices=("paper_safe", "none")),
        Param("zeta3_min", "float", ZETA3_MIN_DEFAULT, "guard: floor on zeta3 (<= 0: off); default F_m/m = 20 N / 4.34 kg", unit="m/s^2"),
        Param("accel_max", "float", ACCEL_MAX_DEFAULT, "guard: bound on |G + p_i'' - Upsilon1^-1 (k1 E - [0,0,psi_i''])| of (26), "
              "enforced by scaling its feedback part (<= 0: off); default 2 g - F_m/m", unit="m/s^2"),
        Param("max_tilt_deg", "float", MAX_TILT_DEFAULT, "guard: limit on the tilt arccos(cos phi cos theta) commanded by eta1 (<= 0: off)",
              unit="deg", high=89.0),
        Param("max_rate", "float", MAX_RATE_DEFAULT, "guard: limit on each commanded Euler rate eta2 of (23) (<= 0: off)", unit="rad/s"),
        Param("thrust_governor", "str", "off", "saturation-aware option (not the paper): scale = scale the feedback part of (26) so "
              "that the thrust (24) stays <= governor_F_max; off (default) = the paper", choices=("off", "scale")),
        Param("governor_F_max", "float", 100.0, "thrust bound of thrust_governor = scale (F_M of (3), Section IV)", unit="N", positive=True),
        Param("m", "float", 4.34, "known mass m_j", unit="kg", positive=True),
        Param("g", "float", 9.8, "gravitational acceleration", unit="m/s^2", positive=True),
        Param("l_d", "float", 6.0, "desired distance", unit="m", positive=True),
        Param("alpha_d", "float", math.pi / 3, "desired incidence angle", unit="rad", low=-math.pi / 2, high=math.pi / 2),
        Param("beta_d", "float", math.pi / 3, "desired bearing angle", unit="rad", low=-math.pi / 2, high=math.pi / 2),
        Param("r_a", "float", 2.0, "minimum avoidance range", unit="m", low=0.0),
        Param("r_c", "float", 15.0, "maximum measurement range", unit="m", positive=True),
        Param("psi_d", "float", 0.0, "desired (constant) yaw psi_d", unit="rad"),
    )

    def setup(self, p) -> None:
        if not (p.r_a < p.l_d < p.r_c):
            raise ParamError(f"block {self.name!r} (proposed): need r_a < l_d < r_c (Assumption 2), "
                             f"got r_a={p.r_a}, l_d={p.l_d}, r_c={p.r_c}")
        self.add_input("l", (), "m", "measured distance l_ij (4) (formation_sensor.l)")
        self.add_input("alpha", (), "rad", "measured incidence angle alpha_ij (4)")
        self.add_input("beta", (), "rad", "bearing angle beta_ij (4)")
        self.add_input("v_leader", 3, "m/s", "leader velocity p_i' (transmitted)")
        self.add_input("a_leader", 3, "m/s^2", "leader acceleration p_i'' (transmitted)")
        self.add_input("psi_leader", (), "rad", "leader yaw psi_i (transmitted)")
        self.add_input("dpsi_leader", (), "rad/s", "leader yaw rate psi_i'")
        self.add_input("ddpsi_leader", (), "rad/s^2", "leader yaw acceleration psi_i''")
        self.add_input("p", 3, "m", "own position p_j")
        self.add_input("v", 3, "m/s", "own velocity p_j'")
        self.add_input("q", 3, "rad", "own Euler angles phi, theta, psi")
        self.add_input("dq", 3, "rad/s", "own Euler-angle rates")
        self.add_output("F", (), "N", "thrust command F (24), before saturation (3)")
        self.add_output("tau", 3, "N*m", "torque tau (25)")
        self.add_output("e1", 3, "1", "unified formation error e1 (12)")
        self.add_output("s1", 3, "1/s", "compensated error s1 = E - xi1 (13)")
        self.add_output("s2", 3, "1", "compensated error s2 = e2 - xi2 (13)")
        self.add_output("s3", 3, "rad/s", "s3 = e3 = q' - eta_bar2 (13), (12) with ERRATA 1")
        self.add_output("zeta", 3, "m/s^2", "zeta1, zeta2, zeta3 of (26) (after the guards)")
        self.add_output("eta1", 2, "1", "virtual control eta1 = [eta11, eta12] (21)-(22) (after the tilt guard)")
        self.add_output("eta2", 3, "rad/s", "virtual control eta2 (23) (after the rate guard)")
        self.add_output("guard_active", (), "1", "1 while a guard changes the command, else 0 (always 0 with guards='none')")
        self.add_output("guard_bits", (), "1", "which guards act: 1 zeta3_min, 2 max_tilt_deg, 4 accel_max, 8 max_rate, 16 thrust_governor")
        self.add_output("k1", (), "1/s", "k1 actually used, from (28)")
        N = p.N
        self.declare_state(np.full(11 + 9 * N, 0.0), state_layout(N))
        self.x0[11:] = p.W0
        self._c = self._constants(p)
        self._c_located = self._c._replace(range_clip=RANGE_CLIP)
        self.declare_indicators(["margin_a", "margin_c"])  # the domain r_a < l < r_c ((12), Remark 3)
        self._memo_key: bytes | None = None
        self._memo_val = None

    @staticmethod
    def _constants(p) -> Consts:
        on = p.guards == "paper_safe"
        s = np.linspace(-p.rbf_spread, p.rbf_spread, p.N) if p.N > 1 else np.zeros(1)
        dim3 = CHI3_DIM if p.chi3_tau == "no_nn" else CHI3_DIM - 3
        centres = [np.repeat(s[:, None], d, axis=1) for d in (CHI1_DIM, CHI2_DIM, dim3)]
        return Consts(
            p.k1_bar, p.k2, p.k3, p.gamma1, p.gamma2, np.array(p.Lambda1), p.Gamma1, p.Gamma2, p.Gamma3,
            p.sigma1, p.sigma2, p.sigma3, p.N, p.width, p.m, p.g, p.l_d, p.alpha_d, p.beta_d, p.r_a, p.r_c,
            p.psi_d, RBF_RAW if p.rbf_input == "raw" else RBF_SQUASHED, centres[0], centres[1], centres[2],
            CHI3_NO_NN if p.chi3_tau == "no_nn" else CHI3_OMIT, p.form == "corrected", p.eta1_ff == "derivative",
            p.zeta3_min if (on and p.zeta3_min > 0) else -math.inf,
            math.tan(math.radians(p.max_tilt_deg)) if (on and p.max_tilt_deg > 0) else 0.0,
            p.accel_max if (on and p.accel_max > 0) else math.inf,
            p.max_rate if (on and p.max_rate > 0) else math.inf,
            np.empty(15 + CHI1_DIM + CHI2_DIM + dim3 + 3 * p.N),
            0.0,
            p.governor_F_max if p.thrust_governor == "scale" else 0.0,
        )

    def guard_settings(self) -> dict:
        """The guards (and the printed/corrected forms) this controller runs with, for run metadata.

        ``active`` lists the guards that are switched on (whether or not they ever act);
        ``guards == "none"`` with an empty list is the paper as written.
        """
        p = self.p
        on = p.guards == "paper_safe"
        out: dict = {"guards": p.guards, "active": [n for n, _ in GUARD_NAMES if on and getattr(p, n) > 0]}
        for n, bit in GUARD_NAMES:
            out[n] = getattr(p, n) if n in out["active"] else None
        out["guard_bits"] = {n: bit for n, bit in GUARD_NAMES}
        if p.thrust_governor != "off":  # the saturation-aware option (absent from the paper's runs' metadata)
            out["thrust_governor"] = p.thrust_governor
            out["governor_F_max"] = p.governor_F_max
            out["guard_bits"]["thrust_governor"] = GUARD_GOVERNOR
        out.update(singularity_rule="(28) as written (exact equality)", form=p.form, eta1_ff=p.eta1_ff,
                   rbf_input=p.rbf_input, rbf_spread=p.rbf_spread, chi3_tau=p.chi3_tau, filter_init=p.filter_init)
        return out

    # -- behaviour --------------------------------------------------------------------------
    def _eval(self, t, x, u):
        key = x.tobytes() + b"".join(a.tobytes() for a in u)
        if key == self._memo_key:
            return self._memo_val
        l, alpha, beta, vl, al, psil, dpsil, ddpsil, pj, vj, q, dq = u
        self._check_domain(t, float(l), q)
        val = proposed_eval(x, float(l), float(alpha), float(beta), vl, al, float(psil), float(dpsil),
                            float(ddpsil), pj, vj, q, dq, self._consts())
        self._memo_key, self._memo_val = key, val
        return val

    def _check_domain(self, t, l, q):
        """The controller exists only for r_a < l < r_c ((12), Remark 3) and |phi|, |theta| < pi/2 ((8))."""
        p = self.p
        if not (p.r_a < l < p.r_c) and not self.events_located:  # located: handle_event raises it
            self._range_error(t, l)
        if not (abs(q[0]) < HALF_PI and abs(q[1]) < HALF_PI):
            raise SimulationError(f"block {self.name!r} (proposed): attitude lost, phi = {math.degrees(q[0]):.4g} deg, "
                                  f"theta = {math.degrees(q[1]):.4g} deg: the state transformation (8) needs "
                                  f"|phi|, |theta| < 90 deg", t)

    def _range_error(self, t, l):
        p = self.p
        raise SimulationError(f"block {self.name!r} (proposed): l = {l:.6g} m is outside (r_a, r_c) = "
                              f"({p.r_a:g}, {p.r_c:g}) m, where the unified error (12) is undefined", t)

    def _consts(self) -> Consts:
        return self._c_located if self.events_located else self._c

    def kernel(self) -> Kernel:
        return Kernel(self._consts(), output=proposed_kernel, fused=True, indicators=proposed_indicators)

    def indicators(self, t, x, u, p):
        l = float(u[0])
        return np.array([l - p.r_a, p.r_c - l])

    def handle_event(self, t, x, u, p, cause):
        """l reached r_a or r_c (located): the controller's domain ends there."""
        self._range_error(t, float(u[0]))

    def output(self, t, x, u, p):
        return self._eval(t, x, u)[0]

    def derivatives(self, t, x, u, p):
        return self._eval(t, x, u)[1]

    def initialize(self, t0, x0, u, p):
        if p.filter_init == "zero":
            return x0
        x = x0.copy()
        y, _ = self._eval(t0, x, u)
        x[0:2] = y[7]  # eta_bar1(0) = eta1(0); eta1 does not depend on eta_bar
        # eta2 depends on eta_bar1 (through e2, and eta_bar1' = 0 now): evaluate again
        y, _ = self._eval(t0, x, u)
        x[2:5] = y[8]  # eta_bar2(0) = eta2(0)
        return x

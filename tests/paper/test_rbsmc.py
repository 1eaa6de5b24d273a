"""Tests of the RB-SMC baseline (blocks/rbsmc.py): its pieces, and the closed loop of Section IV-B.

Closed loop: leader_iv_b -> RBSMCController -> ThrustSaturation (20..100 N) -> quadrotor (1)-(2)
with the paper's d = [sin t, sin t, cos t] N and tau_d = [sin pi t, sin pi t, cos pi t] N*m,
followers at rest and level at p1(0) = [5, 5, 0] (alpha_d = beta_d = pi/3) and p2(0) = [5, -5, 0]
(alpha_d = beta_d = -pi/3), l_d = 6 m, RK4 with dt = 1e-3 s for the full 20 s. One 20 s run of
one follower takes about 5-6 s of wall time on this machine, so the full horizon is affordable;
the two runs are shared by the closed-loop tests (module fixture). Signals are logged every
10 ms (log_every=10): the asserted quantities (position error, thrust) vary on time scales of
0.1 s and more, so the 10 ms samples do not miss their extremes.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from quadform import Diagram, Result, Simulator, SolverOptions
from quadform_blocks.disturbance import Disturbance
from quadform_blocks.leader import LeaderIVB
from quadform_blocks.plant import QuadrotorPlant, coriolis, thrust_direction
from quadform_blocks.rbsmc import RBSMCController, attitude_loop, sat, thrust_and_attitude, virtual_reference
from quadform_blocks.saturation import ThrustSaturation

L_D = 6.0
FOLLOWERS = {
    1: ([5.0, 5.0, 0.0], math.pi / 3, math.pi / 3),
    2: ([5.0, -5.0, 0.0], -math.pi / 3, -math.pi / 3),
}
F_MIN, F_MAX = 20.0, 100.0  # ThrustSaturation defaults = Section IV bounds
T_STOP = 20.0
T_TRANSIENT = 5.0  # both followers are within 0.1 m of the reference from t = 3.7 s on (measured)
T_STEADY = 8.0  # the steady-state window of Table 1 (t >= 8 s)
LEADER_PORTS = [("p", "p_leader"), ("v", "v_leader"), ("a", "a_leader"), ("psi", "psi_leader"),
                ("dpsi", "dpsi_leader"), ("ddpsi", "ddpsi_leader")]


def section_ivb(j: int, **ctrl: object) -> Diagram:
    """The closed loop of Section IV-B for follower j with the RB-SMC baseline."""
    p0, alpha_d, beta_d = FOLLOWERS[j]
    d = Diagram(f"iv_b_rbsmc_{j}")
    d.add(LeaderIVB("leader"))
    d.add(QuadrotorPlant("plant", p0=p0))
    d.add(ThrustSaturation("sat"))
    d.add(Disturbance("d"))
    d.add(Disturbance("tau_d", unit="N*m", omega=math.pi))
    d.add(RBSMCController("ctrl", l_d=L_D, alpha_d=alpha_d, beta_d=beta_d, **ctrl))
    for src, dst in LEADER_PORTS:
        d.connect(f"leader.{src}", f"ctrl.{dst}")
    for s in ("p", "v", "q", "dq"):
        d.connect(f"plant.{s}", f"ctrl.{s}")
    d.connect("ctrl.F", "sat.F")
    d.connect("sat.u", "plant.u")
    d.connect("ctrl.tau", "plant.tau")
    d.connect("d.w", "plant.d")
    d.connect("tau_d.w", "plant.tau_d")
    return d


def run(j: int, t_stop: float, log_every: int = 10, **ctrl: object) -> Result:
    return Simulator(section_ivb(j, **ctrl).build(), SolverOptions(t_stop, 1e-3, log_every=log_every)).run()


@pytest.fixture(scope="module")
def runs() -> dict[int, Result]:
    return {j: run(j, T_STOP) for j in FOLLOWERS}


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


# -- the reference generator (Section IV-B) ----------------------------------------------------

def _yawing_leader(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float, float]:
    """An analytic leader with a non-constant yaw (psi = 0.4 sin 0.9t + 0.3t), so that every
    term of the reference's derivatives is exercised (Section IV-B's leader has psi = 0)."""
    w = 0.7
    p = np.array([5 * math.cos(w * t), 4 * math.sin(w * t), 10 + 2 * t])
    v = np.array([-5 * w * math.sin(w * t), 4 * w * math.cos(w * t), 2.0])
    a = np.array([-5 * w * w * math.cos(w * t), -4 * w * w * math.sin(w * t), 0.0])
    psi = 0.4 * math.sin(0.9 * t) + 0.3 * t
    dpsi = 0.36 * math.cos(0.9 * t) + 0.3
    ddpsi = -0.324 * math.sin(0.9 * t)
    return p, v, a, psi, dpsi, ddpsi


@pytest.mark.parametrize("j", sorted(FOLLOWERS))
def test_reference_derivatives_match_finite_differences(j: int) -> None:
    """p_d' and p_d'' of virtual_reference equal central differences of p_d and p_d'.

    h = 1e-4 s: truncation error h^2/6 |x'''| < 1e-8 (|x'''| < 5 here), rounding
    eps |x| / h < 1e-10; the tolerance 1e-6 is far above both and far below the yaw terms being
    checked (at some of the points they change v_d and a_d by more than 0.1, asserted below, so a
    missing or wrong term fails).
    """
    _, alpha_d, beta_d = FOLLOWERS[j]
    h = 1e-4

    def ref(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return virtual_reference(*_yawing_leader(t), L_D, alpha_d, beta_d)

    yaw_dv, yaw_da = [], []
    for t in np.linspace(0.0, 12.0, 7):
        p_d, v_d, a_d = ref(t)
        (p_m, v_m, _), (p_p, v_p, _) = ref(t - h), ref(t + h)
        np.testing.assert_allclose(v_d, (p_p - p_m) / (2 * h), rtol=0, atol=1e-6)
        np.testing.assert_allclose(a_d, (v_p - v_m) / (2 * h), rtol=0, atol=1e-6)
        _, v_i, a_i, *_ = _yawing_leader(t)
        yaw_dv.append(np.linalg.norm(v_d - v_i))
        yaw_da.append(np.linalg.norm(a_d - a_i))
    assert max(yaw_dv) > 0.1 and max(yaw_da) > 0.1  # the yaw terms are exercised


@pytest.mark.parametrize("j", sorted(FOLLOWERS))
@pytest.mark.parametrize("psi_i", [0.0, 0.7, -1.2])
def test_reference_realizes_the_desired_formation(j: int, psi_i: float) -> None:
    """At p_j = p_d, the relative coordinates (4) of the leader are exactly (l_d, alpha_d, beta_d)."""
    _, alpha_d, beta_d = FOLLOWERS[j]
    p_i = np.array([1.0, -2.0, 10.0])
    p_d, _, _ = virtual_reference(p_i, np.zeros(3), np.zeros(3), psi_i, 0.0, 0.0, L_D, alpha_d, beta_d)
    dx, dy, dz = p_i - p_d
    l = math.sqrt(dx * dx + dy * dy + dz * dz)
    alpha = math.atan2(dz, math.hypot(dx, dy))
    beta = psi_i - math.atan2(dy, dx)
    assert l == pytest.approx(L_D, abs=1e-12)
    assert alpha == pytest.approx(alpha_d, abs=1e-12)
    assert math.remainder(beta - beta_d, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


# -- thrust/attitude extraction and the inner loop ---------------------------------------------

def test_thrust_and_attitude_realize_the_commanded_acceleration() -> None:
    """Without the tilt guard active, F/m R(phi_c, theta_c, psi_d) = a_c + G exactly (the R of (1))."""
    rng = np.random.default_rng(1)
    m, g = 4.34, 9.8
    for _ in range(50):
        a_c = rng.uniform([-4, -4, -5], [4, 4, 8])
        psi_d = rng.uniform(-math.pi, math.pi)
        F, phi_c, theta_c = thrust_and_attitude(a_c, m, g, psi_d, tilt_max=1.5, uz_min=0.1)
        np.testing.assert_allclose(F / m * thrust_direction(phi_c, theta_c, psi_d), a_c + [0, 0, g], atol=1e-12)


def test_tilt_guard_limits_the_commanded_tilt() -> None:
    """A large horizontal command is scaled to exactly tilt_max from vertical, keeping u_z."""
    m, g, tilt_max = 4.34, 9.8, math.pi / 4
    F, phi_c, theta_c = thrust_and_attitude(np.array([30.0, -20.0, 0.0]), m, g, 0.3, tilt_max, 1.0)
    r = thrust_direction(phi_c, theta_c, 0.3)
    assert math.acos(r[2]) == pytest.approx(tilt_max, abs=1e-12)
    assert F / m * r[2] == pytest.approx(g, abs=1e-12)
    F, _, _ = thrust_and_attitude(np.array([0.0, 0.0, -30.0]), m, g, 0.0, tilt_max, 1.0)
    assert F == pytest.approx(m * 1.0, abs=1e-12)  # u_z floored at uz_min


def test_attitude_loop_gives_the_designed_sliding_dynamics() -> None:
    """With J_n = J and no disturbance, (2) under tau gives s_q' = -e_q - k s_q - eta sat(s_q/b)."""
    rng = np.random.default_rng(2)
    J = np.array([0.082, 0.0845, 0.1377])
    c, k, eta, b = np.array([10.0, 8.0, 6.0]), np.array([10.0, 12.0, 5.0]), np.full(3, 15.0), np.full(3, 0.5)
    for _ in range(20):
        q, dq, q_d, dq_d, ddq_d = (rng.uniform(-0.5, 0.5, 3) for _ in range(5))
        tau = attitude_loop(q, dq, q_d, dq_d, ddq_d, J, c, k, eta, b, True)
        ddq = (coriolis(dq, J, "physical") + tau) / J  # plant (2)
        e_q, e_w = q - q_d, dq - dq_d
        s = e_w + c * e_q
        np.testing.assert_allclose(ddq - ddq_d + c * e_w, -e_q - k * s - eta * sat(s / b), atol=1e-12)


# -- closed loop of Section IV-B ----------------------------------------------------------------

@pytest.mark.parametrize("j", sorted(FOLLOWERS))
def test_follower_converges_to_the_virtual_reference(runs: dict[int, Result], j: int) -> None:
    """Position error ||p - p_d|| < 0.1 m for t >= 5 s, RMS < 0.05 m for t >= 8 s.

    Why these bounds: in steady state the outer sliding variable stays inside its boundary layer,
    where each axis obeys e'' + (c+K) e' + (1 + cK) e = d_k/m with K = k_pos + eta_pos/boundary_pos
    = 7, c = 1; the paper's d (|d_k| <= 1 N at 1 rad/s) then gives an amplitude
    (1/4.34)/|7 + 8i| = 0.022 m per axis, i.e. ||e|| <= 0.031 m and RMS 0.027 m (measured: max
    0.037 m, RMS 0.030 m - the rest is the lag of the attitude loop, which the hierarchical design
    neglects). The bounds leave a factor ~2-3 over that and are 50-150 times below the initial
    errors (5.6 m and 15.5 m), so a wrong sign or a missing feedforward fails them.
    """
    res = runs[j]
    t = res.t
    e = np.linalg.norm(res["plant.p"] - res["ctrl.p_ref"], axis=1)
    assert e[0] > 5.0  # the transient is a real one
    after = t >= T_TRANSIENT
    assert e[after].max() < 0.1
    assert rms(e[t >= T_STEADY]) < 0.05


@pytest.mark.parametrize("j", sorted(FOLLOWERS))
def test_formation_geometry_after_transient(runs: dict[int, Result], j: int) -> None:
    """(4) evaluated on the simulated positions: l, alpha, beta reach l_d, alpha_d, beta_d.

    A position error below 0.1 m (previous test) bounds |l - l_d| by 0.1 m, |alpha - alpha_d| by
    0.1/(l_d - 0.1) rad and |beta - beta_d| by 0.1/(l_d cos alpha_d - 0.1) rad (horizontal lever
    3 m); this checks the sign convention of the reference against (4)-(5) in the closed loop.
    """
    _, alpha_d, beta_d = FOLLOWERS[j]
    res = runs[j]
    after = res.t >= T_TRANSIENT
    dx = (res["leader.p"] - res["plant.p"])[after]
    l = np.linalg.norm(dx, axis=1)
    alpha = np.arctan2(dx[:, 2], np.hypot(dx[:, 0], dx[:, 1]))
    beta = res["leader.psi"][after] - np.arctan2(dx[:, 1], dx[:, 0])
    assert np.abs(l - L_D).max() < 0.1
    assert np.abs(alpha - alpha_d).max() < 0.1 / (L_D - 0.1)
    assert np.abs(np.remainder(beta - beta_d + math.pi, 2 * math.pi) - math.pi).max() < 0.1 / (L_D * math.cos(alpha_d) - 0.1)


@pytest.mark.parametrize("j", sorted(FOLLOWERS))
def test_thrust_within_bounds_after_transient(runs: dict[int, Result], j: int) -> None:
    """After the transient the unsaturated command F stays inside [F_m, F_M] (saturation inactive).

    In steady state F is m g = 42.5 N plus the outer loop's response to the leader's acceleration
    and to d (a few N), far from both bounds. Follower 2 must climb 15 m and starts saturated
    (F(0) > F_M): the saturation is exercised, not bypassed.
    """
    res = runs[j]
    after = res.t >= T_TRANSIENT
    F = res["ctrl.F"][after]
    assert F.min() > F_MIN and F.max() < F_MAX
    assert not res["sat.saturated"][after].any()
    if j == 2:
        assert res["ctrl.F"][0] > F_MAX and res["sat.saturated"][0] == 1.0


@pytest.mark.parametrize("j", sorted(FOLLOWERS))
def test_run_is_finite_and_attitude_stays_within_tilt_guard(runs: dict[int, Result], j: int) -> None:
    """No NaN/inf anywhere; |phi|, |theta| <= tilt_max (45 deg) + 5 deg.

    The desired tilt is limited to 45 deg; the inner loop's tracking error in the transient is a
    few degrees (measured: max |q - q_des| = 1.8 deg after 0.3 s, 12 deg at t = 0 from the level start), hence the 5 deg margin.
    """
    res = runs[j]
    assert np.isfinite(res.data).all()
    assert np.abs(res["plant.q"][:, :2]).max() < math.radians(50.0)
    assert res.t[-1] == pytest.approx(T_STOP)


def test_torque_effort_grows_with_inner_loop_gain() -> None:
    """Raising the attitude reaching gain k_att raises the torque effort (Section IV-B's mechanism).

    At t = 0 the follower is level while the filtered command q_d(0) = q_c(0) is not, so with
    e_w = 0 and q_d'' = 0 the law gives exactly tau(0) = -J_n ((1 + c k) e_q + eta sat(c e_q / b)),
    e_q = -q_d(0): linear in k. The peak of ||tau|| and the RMS of ||tau|| over the first second
    (where the attitude errors are) must both increase strictly with k (3 s runs of follower 1;
    later the torque is dominated by the cancellation of tau_d, which does not depend on k).
    """
    peaks, rms_1s = [], []
    for k in (5.0, 20.0, 80.0):
        res = run(1, 3.0, log_every=1, k_att=k)
        ctrl = RBSMCController("c", k_att=k)
        p = ctrl.p
        e_q = -res["ctrl.q_des"][0]
        e_q[2] = 0.0
        s = p.c_att * e_q
        expected = -p.J * ((1 + p.c_att * p.k_att) * e_q + p.eta_att * sat(s / p.boundary_att))
        np.testing.assert_allclose(res["ctrl.tau"][0], expected, rtol=1e-9, atol=1e-12)
        tau = np.linalg.norm(res["ctrl.tau"], axis=1)
        peaks.append(tau.max())
        rms_1s.append(rms(tau[res.t <= 1.0]))
    assert peaks[0] < peaks[1] < peaks[2]
    assert rms_1s[0] < rms_1s[1] < rms_1s[2]
    assert peaks[2] > 3 * peaks[0]  # tau(0) ~ (1 + 10 k) e_q: the k = 80 peak is ~7x the k = 5 one


def test_filter_start_avoids_the_initial_torque_spike() -> None:
    """Starting the command filter at the command (default) instead of zero lowers the t = 0 torque
    (ERRATA, 'Gaps': zero-started filters cause a torque spike). Short 0.5 s runs of follower 1."""
    peak = {}
    for init in ("command", "zero"):
        res = run(1, 0.5, log_every=1, filter_init=init)
        peak[init] = np.linalg.norm(res["ctrl.tau"], axis=1).max()
    assert peak["zero"] > 1.5 * peak["command"]  # measured 8.7 vs 3.9 N*m over the full run

"""The first blocks against physics: plant (1)-(2), saturation (3), leaders, disturbances."""
from __future__ import annotations

import math

import numpy as np
import pytest

from quadform import Diagram, Simulator, SolverOptions
from quadform.stdblocks import Constant
from quadform_blocks.disturbance import Disturbance
from quadform_blocks.leader import LeaderExpression, LeaderIVA, LeaderIVB
from quadform_blocks.plant import QuadrotorPlant, coriolis, thrust_direction
from quadform_blocks.saturation import ThrustSaturation, saturate

M, G = 4.34, 9.8
JX, JY, JZ = 0.082, 0.0845, 0.1377


def plant_loop(F: float, tau=(0.0, 0.0, 0.0), t_stop=2.0, dt=1e-3, F_min=20.0, F_max=100.0, **plant):
    """Plant driven through the saturation block by constant thrust/torque, no disturbance."""
    d = Diagram("loop")
    d.add(QuadrotorPlant("plant", **plant))
    d.add(ThrustSaturation("sat", F_min=F_min, F_max=F_max))
    d.add(Constant("F", value=F, unit="N"))
    d.add(Constant("tau", value=list(tau), unit="N*m"))
    d.add(Constant("zf", value=[0.0, 0.0, 0.0], unit="N"))
    d.add(Constant("zt", value=[0.0, 0.0, 0.0], unit="N*m"))
    for a, b in [("F.y", "sat.F"), ("sat.u", "plant.u"), ("tau.y", "plant.tau"), ("zf.y", "plant.d"), ("zt.y", "plant.tau_d")]:
        d.connect(a, b)
    return Simulator(d.build(), SolverOptions(t_stop=t_stop, dt=dt)).run()


def test_hover_equilibrium_at_mg():
    res = plant_loop(M * G, p0=[1.0, 2.0, 3.0])
    # F = m g exactly balances gravity: every state stays where it started (to rounding).
    assert np.abs(res["plant.p"] - [1.0, 2.0, 3.0]).max() < 1e-12
    assert np.abs(res["plant.v"]).max() < 1e-12
    assert np.abs(res["plant.q"]).max() == 0.0


def test_free_fall_when_thrust_saturates_at_zero():
    # F = 0 through a saturation with F_m = 0 gives u = 0: free fall z = z0 - g t^2 / 2,
    # a quadratic that RK4 integrates exactly (error at rounding level).
    res = plant_loop(0.0, F_min=0.0, p0=[0.0, 0.0, 100.0], t_stop=2.0)
    t = res.t
    assert np.allclose(res["plant.p"][:, 2], 100.0 - 0.5 * G * t**2, atol=1e-10)
    assert np.allclose(res["sat.u"], 0.0)


def test_saturation_floor_keeps_thrust_at_F_min():
    # With the paper's F_m = 20 N, F = 0 is lifted to 20 N: z'' = 20/m - g, not -g.
    res = plant_loop(0.0, p0=[0.0, 0.0, 100.0], t_stop=1.0)
    assert np.allclose(res["sat.u"], 20.0)
    assert np.all(res["sat.saturated"] == 1.0)
    assert res["plant.p"][-1, 2] == pytest.approx(100.0 + 0.5 * (20.0 / M - G), abs=1e-10)


@pytest.mark.parametrize("F,expected,flag", [(10.0, 20.0, 1.0), (20.0, 20.0, 0.0), (55.5, 55.5, 0.0), (100.0, 100.0, 0.0), (250.0, 100.0, 1.0)])
def test_saturation_limits(F, expected, flag):
    sat = ThrustSaturation("s")
    u, saturated = sat.output(0.0, None, (np.array(F),), sat.p)
    assert u == expected and saturated == flag
    assert saturate(F, 20.0, 100.0) == expected


def test_yaw_only_torque_response():
    tz = 0.05
    res = plant_loop(M * G, tau=(0.0, 0.0, tz), t_stop=2.0)
    t = res.t
    q = res["plant.q"]
    # J q'' = C(q') + tau; with phi' = theta' = 0, C = 0 so psi = tau_z t^2 / (2 Jz) exactly.
    assert np.allclose(q[:, 2], tz * t**2 / (2 * JZ), atol=1e-12)
    assert np.abs(q[:, :2]).max() == 0.0
    # yaw does not tilt the thrust: the vehicle keeps hovering
    assert np.abs(res["plant.p"]).max() < 1e-12


def test_thrust_direction_matches_rotation_matrix():
    rng = np.random.default_rng(1)
    for _ in range(20):
        phi, th, psi = rng.uniform(-1.2, 1.2, 3)
        Rz = np.array([[math.cos(psi), -math.sin(psi), 0], [math.sin(psi), math.cos(psi), 0], [0, 0, 1]])
        Ry = np.array([[math.cos(th), 0, math.sin(th)], [0, 1, 0], [-math.sin(th), 0, math.cos(th)]])
        Rx = np.array([[1, 0, 0], [0, math.cos(phi), -math.sin(phi)], [0, math.sin(phi), math.cos(phi)]])
        # R(q) of (1) is the third column of the ZYX rotation Rz Ry Rx (the body z axis)
        assert np.allclose(thrust_direction(phi, th, psi), (Rz @ Ry @ Rx)[:, 2], atol=1e-14)


def test_errata6_coriolis_first_entry_conserves_energy_only_when_corrected():
    """ERRATA 6: with C1 = (Jy - Jz) th' psi' the torque-free kinetic energy 1/2 q'^T J q' is
    conserved (q'^T C = 0 for every rate); with the printed (Jx - Jz) it is not."""
    J = np.array([JX, JY, JZ])
    rng = np.random.default_rng(0)
    for _ in range(10):
        dq = rng.normal(size=3)
        assert abs(dq @ coriolis(dq, J, "physical")) < 1e-15
        printed = dq @ coriolis(dq, J, "as_printed")
        assert abs(printed - (JX - JY) * dq.prod()) < 1e-15 and abs(printed) > 1e-6
    # and along a simulated tumble, the energy drifts only by the RK4 error with the fix
    def energy(form):
        res = plant_loop(M * G, t_stop=3.0, dq0=[1.0, -2.0, 3.0], coriolis=form)
        dqs = res["plant.dq"]
        e = 0.5 * (dqs**2 * J).sum(axis=1)
        return abs(e[-1] - e[0]) / e[0]
    assert energy("physical") < 1e-9
    assert energy("as_printed") > 1e-3


LEADERS = [LeaderIVA("a"), LeaderIVB("b"),
           LeaderExpression("e", x="3*sin(0.7*t) + t**2/10", y="cos(2*t)", z="5 + exp(-t)", psi="0.3*sin(t)")]


@pytest.mark.parametrize("leader", LEADERS, ids=lambda b: b.type_name)
def test_leader_derivatives_match_finite_differences(leader):
    h = 1e-5
    for t in (0.0, 1.3, 7.7, 19.0):
        y = lambda s: leader.output(s, None, (), leader.p)
        p_m, v_m, a_m, psi_m, dpsi_m, _ = y(t - h)
        p_p, v_p, a_p, psi_p, dpsi_p, _ = y(t + h)
        p0, v0, a0, psi0, dpsi0, ddpsi0 = y(t)
        # central differences have error h^2 |f'''| / 6 ~ 1e-10 * O(10) for these paths; with
        # rounding eps |f| / h ~ 1e-10 * 20 the bound 1e-7 leaves a clear margin.
        assert np.allclose((p_p - p_m) / (2 * h), v0, atol=1e-7)
        assert np.allclose((v_p - v_m) / (2 * h), a0, atol=1e-7)
        assert (psi_p - psi_m) / (2 * h) == pytest.approx(dpsi0, abs=1e-7)
        assert (dpsi_p - dpsi_m) / (2 * h) == pytest.approx(ddpsi0, abs=1e-7)


def test_paper_leaders_match_section_iv():
    a, b = LeaderIVA("a"), LeaderIVB("b")
    w = math.pi / 10
    for t in (0.0, 2.5, 13.0):
        pa = a.output(t, None, (), a.p)[0]
        assert np.allclose(pa, [20 * math.cos(w * t), 20 * math.sin(w * t), 18 - 9 * math.cos(w * t)], atol=1e-12)
        pb = b.output(t, None, (), b.p)[0]
        assert np.allclose(pb, [5 * math.cos(w * t), 4 * math.sin(w * t), 10 + 5 * math.sin(math.pi * t / 60)], atol=1e-12)


def test_expression_leader_equals_analytic_iv_a():
    e = LeaderExpression("e", x="20*cos(pi*t/10)", y="20*sin(pi*t/10)", z="18 - 9*cos(pi*t/10)")
    a = LeaderIVA("a")
    for t in np.linspace(0, 20, 11):
        for ye, ya in zip(e.output(t, None, (), e.p), a.output(t, None, (), a.p)):
            assert np.allclose(ye, ya, atol=1e-12)


def test_paper_disturbances():
    d = Disturbance("d")
    td = Disturbance("td", unit="N*m", omega=math.pi)
    for t in (0.0, 0.4, 3.0):
        assert np.allclose(d.output(t, None, (), d.p)[0], [math.sin(t), math.sin(t), math.cos(t)], atol=1e-15)
        assert np.allclose(td.output(t, None, (), td.p)[0], [math.sin(math.pi * t), math.sin(math.pi * t), math.cos(math.pi * t)], atol=1e-15)
    assert d.outputs[0].unit == "N" and td.outputs[0].unit == "N*m"


def test_random_disturbance_is_seeded_and_bounded():
    a = Disturbance("a", kind="random", seed=7, bound=2.5)
    b = Disturbance("b", kind="random", seed=7, bound=2.5)
    c = Disturbance("c", kind="random", seed=8, bound=2.5)
    ts = np.linspace(0, 50, 2001)
    wa = np.array([a.output(t, None, (), a.p)[0] for t in ts])
    wb = np.array([b.output(t, None, (), b.p)[0] for t in ts])
    wc = np.array([c.output(t, None, (), c.p)[0] for t in ts])
    assert np.array_equal(wa, wb)
    assert not np.allclose(wa, wc)
    norms = np.linalg.norm(wa, axis=1)
    assert norms.max() <= 2.5  # Assumption 1 with d-bar = bound
    assert norms.max() > 0.5  # and it is not trivially small

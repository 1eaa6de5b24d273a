"""Closed loop of Section IV-A with the proposed controller, the sensor and the metrics.

Scenario (Section IV-A): leader_iv_a; follower R1 from p(0) = [15, 5, 0] with alpha_d = beta_d
= +pi/3, R2 from [15, 0, 0] with alpha_d = beta_d = -pi/3; l_d = 6 m, r_a = 2 m, r_c = 15 m;
d = [sin t, sin t, cos t] N, tau_d = [sin pi t, sin pi t, cos pi t] N*m; saturation 20..100 N;
followers start at rest, level; RK4 with dt = 1e-3 s for 20 s (logged every 10 steps).
Each full run takes ~17 s here (two followers, pure Python), so every run is made once per
module and shared by the tests that read it.

Figures obtained (see blocks/CONTROLLER_NOTES.md) -- default controller (guards paper_safe,
raw RBF input): RMS ||e1|| for t >= 8 s = 0.028 (R1), 0.032 (R2) against Table 1's
0.0431 / 0.0472; (5,5,5): 0.010 / 0.010 (paper 0.026 / 0.0287); (7,7,7): 0.0071 / 0.0064
(paper 0.0186 / 0.0206). The literal controller (guards none) loses R2's attitude at t = 1.45 s.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest

from quadform import Diagram, SimulationError, Simulator, SolverOptions
from quadform.ports import Port
from quadform.result import Result, SignalInfo
from quadform.stdblocks import Constant
from quadform_blocks.disturbance import Disturbance
from quadform_blocks.leader import HarmonicLeader, LeaderIVA
from quadform_blocks.metrics import formation_summary
from quadform_blocks.plant import QuadrotorPlant
from quadform_blocks.proposed import ProposedController
from quadform_blocks.saturation import ThrustSaturation
from quadform_blocks.sensor import FormationSensor

T_END, DT, LOG_EVERY = 20.0, 1e-3, 10
FOLLOWERS = {1: ([15.0, 5.0, 0.0], math.pi / 3, math.pi / 3), 2: ([15.0, 0.0, 0.0], -math.pi / 3, -math.pi / 3)}
TABLE1 = {(3, 3, 2): (0.0431, 0.0472), (5, 5, 5): (0.026, 0.0287), (7, 7, 7): (0.0186, 0.0206)}


def build_iv_a(ctrl: dict | None = None, followers=(1, 2), on_violation: str = "stop"):
    """Diagram of Section IV-A and the ``formation`` list for ``formation_summary``."""
    ctrl = dict(ctrl or {})
    D = Diagram("iv_a")
    D.add(LeaderIVA("leader"))
    D.add(Disturbance("d"))  # paper's d_j
    D.add(Disturbance("tau_d", unit="N*m", omega=math.pi))  # paper's tau_d,j
    formation, guards = [], {}
    for j in followers:
        p0, a_d, b_d = FOLLOWERS[j]
        pl, sa, se, co = f"plant{j}", f"sat{j}", f"sensor{j}", f"ctrl{j}"
        D.add(QuadrotorPlant(pl, p0=p0))
        D.add(ThrustSaturation(sa, F_min=20.0, F_max=100.0))
        D.add(FormationSensor(se, alpha_d=a_d, beta_d=b_d, on_violation=on_violation))
        c = D.add(ProposedController(co, alpha_d=a_d, beta_d=b_d, **ctrl))
        guards[co] = c.guard_settings()
        for port in ("p", "v", "psi", "dpsi"):
            D.connect(f"leader.{port}", f"{se}.{port}_leader")
        D.connect(f"{pl}.p", f"{se}.p")
        D.connect(f"{pl}.v", f"{se}.v")
        for port in ("l", "alpha", "beta"):
            D.connect(f"{se}.{port}", f"{co}.{port}")
        for port, dst in (("v", "v_leader"), ("a", "a_leader"), ("psi", "psi_leader"), ("dpsi", "dpsi_leader"), ("ddpsi", "ddpsi_leader")):
            D.connect(f"leader.{port}", f"{co}.{dst}")
        for port in ("p", "v", "q", "dq"):
            D.connect(f"{pl}.{port}", f"{co}.{port}")
        D.connect(f"{co}.F", f"{sa}.F")
        D.connect(f"{sa}.u", f"{pl}.u")
        D.connect(f"{co}.tau", f"{pl}.tau")
        D.connect("d.w", f"{pl}.d")
        D.connect("tau_d.w", f"{pl}.tau_d")
        formation.append({"name": f"R{j}", "sensor": se, "controller": co, "plant": pl, "saturation": sa, "r_a": 2.0, "r_c": 15.0})
    return D, formation, guards


@lru_cache(maxsize=None)
def run_iv_a(ctrl_items: tuple = (), followers=(1, 2), t_end: float = T_END):
    """(result, error or None, summary) of one run; cached per module."""
    D, formation, guards = build_iv_a(dict(ctrl_items), followers)
    sim = Simulator(D.build(), SolverOptions(t_end, DT, log_every=LOG_EVERY))
    try:
        res, err = sim.run(meta={"guards": guards}), None
    except SimulationError as e:
        res, err = e.result, e
    return res, err, formation_summary(res, formation)["followers"]


def gains(k):
    return (("k1_bar", float(k[0])), ("k2", float(k[1])), ("k3", float(k[2])))


# -- default controller -------------------------------------------------------------------------
def test_default_controller_converges_safely():
    res, err, s = run_iv_a()
    assert err is None, err
    assert res.t[-1] == pytest.approx(T_END)
    for name, paper in zip(("R1", "R2"), TABLE1[(3, 3, 2)]):
        f = s[name]
        assert f["safe"], f
        # Table 1 gives 0.0431 / 0.0472; we obtain 0.028 / 0.032 (see module docstring). The bound
        # is "same order of magnitude": within a factor 10 either way of the paper's value.
        assert paper / 10 < f["rms_e1_ss"] < paper * 10, f
        # converged: the steady-state error is a small fraction of the whole-run error
        assert f["rms_e1_ss"] < 0.2 * f["rms_e1"], f
        # torques "not large" (Section IV-A): RMS of ||tau|| is 2.2 / 1.4 N*m here
        assert f["rms_tau"] < 5.0, f
    # the guards are inactive in steady state (their last action is at t < 5 s)
    ss = res.t >= 8.0
    for j in (1, 2):
        assert np.all(res[f"ctrl{j}.guard_active"][ss] == 0.0)
    assert res.meta["guards"]["ctrl1"]["active"] == ["zeta3_min", "max_tilt_deg", "accel_max", "max_rate"]


def test_table1_rms_decreases_with_the_gains():
    rms = {k: run_iv_a(gains(k))[2] for k in TABLE1}
    for k in TABLE1:
        assert run_iv_a(gains(k))[1] is None
        for name in ("R1", "R2"):
            assert rms[k][name]["safe"]
    for name in ("R1", "R2"):
        seq = [rms[k][name]["rms_e1_ss"] for k in TABLE1]
        assert seq[0] > seq[1] > seq[2], (name, seq)
        for k, v in zip(TABLE1, seq):  # order of magnitude of Table 1 (factor 10, see above)
            paper = TABLE1[k][0 if name == "R1" else 1]
            assert paper / 10 < v < paper * 10, (name, k, v, paper)


# -- the literal controller (guards none) ---------------------------------------------------------
def test_literal_controller_loses_follower2_attitude():
    """The paper as written (typos 1-5 fixed, guards off): R2 starts 9 m below a leader it must
    end 5.2 m above; zeta3 asks for ~75 m/s^2 (F ~ 320 N, saturated at 100 N), then falls towards
    0 while R2 is far from its formation, so (21)-(22) command a near-vertical roll: the attitude
    leaves the domain of (8) at t ~ 1.45 s. Rule (28) does not act (it excludes zeta3 = 0 only)."""
    res, err, s = run_iv_a((("guards", "none"),))
    assert isinstance(err, SimulationError)
    assert "ctrl2" in str(err) and "attitude lost" in str(err)
    assert 1.0 < err.t < 2.0
    z3 = res["ctrl2.zeta"][:, 2]
    F = res["ctrl2.F"]
    assert z3[0] > 50.0 and F[0] > 300.0  # the initial demand: several hundred newtons
    assert s["R2"]["thrust_saturated_s"] >= 0.5
    assert z3.min() < 2.0  # zeta3 collapses towards 0 ...
    eta1 = res["ctrl2.eta1"]
    tilt_cmd = np.degrees(np.arccos(1.0 / np.sqrt((1 + eta1[:, 0] ** 2) * (1 + eta1[:, 1] ** 2))))
    assert tilt_cmd.max() > 80.0  # ... and eta1 commands an almost vertical thrust axis
    assert np.all(res["ctrl2.guard_active"] == 0.0) and np.all(res["ctrl2.k1"] == 3.0)
    assert s["R1"]["safe"] and s["R2"]["safe"]  # the range was never violated: it is an attitude loss


def test_literal_controller_is_fine_for_follower1_alone():
    """R1 (starting near its desired angles) converges without any guard."""
    res, err, s = run_iv_a((("guards", "none"),), followers=(1,))
    assert err is None, err
    f = s["R1"]
    assert f["safe"] and f["rms_e1_ss"] < 10 * TABLE1[(3, 3, 2)][0]
    assert np.all(res["ctrl1.guard_active"] == 0.0)


def test_errata4_printed_form_loses_the_leader():
    """(23) with the printed Upsilon3^T Upsilon1 s1 (ERRATA 4), even with the guards on: the
    cross terms of (34) no longer cancel and R2 drifts out of range -- the sensor stops the run."""
    res, err, s = run_iv_a((("form", "as_printed"),))
    assert isinstance(err, SimulationError)
    assert "sensor2" in str(err) and "r_c" in str(err) and "leader lost" in str(err)
    assert err.t < 2.0
    assert s["R2"]["l_max"] > 14.5


def test_errata3_printed_feedforward_degrades_tracking():
    """(23) with the printed [eta_bar1; 0] (ERRATA 3) and the guards on still converges here, but
    with a larger steady-state error than the corrected [eta_bar1'; 0] (0.051 / 0.044 vs 0.028 /
    0.032)."""
    _, err, s = run_iv_a((("eta1_ff", "as_printed"),))
    _, err0, s0 = run_iv_a()
    assert err is None and err0 is None
    for name in ("R1", "R2"):
        assert s[name]["rms_e1_ss"] > 1.2 * s0[name]["rms_e1_ss"]


# -- filter initialisation -------------------------------------------------------------------------
def _inputs_at_t0():
    leader, plant = LeaderIVA("leader"), QuadrotorPlant("plant", p0=FOLLOWERS[2][0])
    pl, vl, al, psil, dpsil, ddpsil = leader.output(0.0, None, (), leader.p)
    p, v, q, dq = plant.output(0.0, plant.x0, (), plant.p)
    sensor = FormationSensor("s", alpha_d=-math.pi / 3, beta_d=-math.pi / 3)
    l, a, b = sensor.output(0.0, None, (pl, vl, np.array(psil), np.array(dpsil), p, v), sensor.p)[:3]
    return tuple(np.asarray(z, dtype=float) for z in (l, a, b, vl, al, psil, dpsil, ddpsil, p, v, q, dq))


@pytest.mark.parametrize("guards", ["none", "paper_safe"])
def test_filter_init_virtual_starts_at_the_virtual_controls(guards):
    u = _inputs_at_t0()
    ctrl = ProposedController("c", alpha_d=-math.pi / 3, beta_d=-math.pi / 3, guards=guards)
    x = ctrl.initialize(0.0, ctrl.x0.copy(), u, ctrl.p)
    y = ctrl.output(0.0, x, u, ctrl.p)
    assert np.allclose(x[0:2], y[7]) and np.allclose(x[2:5], y[8])  # eta_bar1 = eta1, eta_bar2 = eta2
    assert np.abs(y[7]).max() > 0.1  # not trivially zero
    assert np.all(x[5:] == 0.0)  # xi(0) = 0 (14), W_hat(0) = 0
    z = ProposedController("z", alpha_d=-math.pi / 3, beta_d=-math.pi / 3, guards=guards, filter_init="zero")
    assert np.all(z.initialize(0.0, z.x0.copy(), u, z.p) == 0.0)


def test_zero_filter_init_gives_a_torque_spike_without_guards():
    """ERRATA 'gaps': eta_bar(0) = 0 makes eta_bar1' = gamma1 eta1 huge at t = 0; the literal
    controller then spikes the torque within the first 10 ms (65 N*m here, against 22 N*m at
    most with eta_bar(0) at the virtual controls)."""
    peaks = {}
    for init in ("virtual", "zero"):
        res, err, _ = run_iv_a((("guards", "none"), ("filter_init", init)), t_end=0.3)
        assert err is None
        peaks[init] = max(np.linalg.norm(res[f"ctrl{j}.tau"], axis=1).max() for j in (1, 2))
    assert peaks["zero"] > 2.0 * peaks["virtual"], peaks


def test_guard_settings_record_the_configuration():
    lit = ProposedController("c", guards="none").guard_settings()
    assert lit["guards"] == "none" and lit["active"] == [] and lit["zeta3_min"] is None
    one = ProposedController("c", max_tilt_deg=0.0, max_rate=-1.0).guard_settings()
    assert one["active"] == ["zeta3_min", "accel_max"] and one["max_tilt_deg"] is None
    assert one["form"] == "corrected" and one["rbf_input"] == "raw"


# -- the sensor ------------------------------------------------------------------------------------
def _falling_follower(on_violation, locate=True):
    """Leader hovering at 10 m; follower 6 m below it with zero thrust: free fall, so
    l(t) = 6 + g t^2 / 2 reaches r_c = 15 m at t = sqrt(18 / 9.8) = 1.3553 s."""
    D = Diagram("fall")
    D.add(HarmonicLeader("leader", offset=[0.0, 0.0, 10.0]))
    D.add(QuadrotorPlant("plant", p0=[0.0, 0.0, 4.0]))
    D.add(Constant("zero_u", value=0.0, unit="N"))
    D.add(Constant("zero3", value=[0.0, 0.0, 0.0], unit="N*m"))
    D.add(Constant("zero_d", value=[0.0, 0.0, 0.0], unit="N"))
    D.add(FormationSensor("sensor", alpha_d=math.pi / 3, on_violation=on_violation, locate=locate))
    for port in ("p", "v", "psi", "dpsi"):
        D.connect(f"leader.{port}", f"sensor.{port}_leader")
    D.connect("plant.p", "sensor.p")
    D.connect("plant.v", "sensor.v")
    D.connect("zero_u.y", "plant.u")
    D.connect("zero3.y", "plant.tau")
    D.connect("zero3.y", "plant.tau_d")
    D.connect("zero_d.y", "plant.d")
    return Simulator(D.build(), SolverOptions(2.0, 1e-3))


def test_sensor_stops_when_the_leader_is_lost():
    with pytest.raises(SimulationError) as info:
        _falling_follower("stop").run()
    e = info.value
    t_lost = math.sqrt(2 * 9.0 / 9.8)
    # the crossing of r_c is located inside its step (quadform.events, bracket 1e-10 s); RK4 is exact
    # for the free fall (a quadratic in t), so only the bracket separates it from the closed form
    assert 0 <= e.t - t_lost <= 1e-9
    msg = str(e)
    assert "'sensor'" in msg and "r_c = 15 m" in msg and "leader lost" in msg and "l = 15 m" in msg
    assert e.result.t[-1] < t_lost  # the partial log stops there
    assert [ev.t for ev in e.result.events] == [e.t] and e.result.events[0].indicators == ("margin_c",)


def test_sensor_without_location_stops_at_the_first_stage_beyond_the_bound():
    """locate: false (or solve_ivp): the check of the sensor's own output, at an RK4 stage."""
    with pytest.raises(SimulationError) as info:
        _falling_follower("stop", locate=False).run()
    t_lost = math.sqrt(2 * 9.0 / 9.8)
    assert t_lost - 1e-3 <= info.value.t <= t_lost + 1e-3 and "leader lost" in str(info.value)


def test_sensor_flag_mode_keeps_running():
    res = _falling_follower("flag").run()
    t_lost = math.sqrt(2 * 9.0 / 9.8)
    assert [e.t for e in res.events] == pytest.approx([t_lost], abs=1e-9)  # located, the run goes on
    inr = res["sensor.in_range"]
    assert np.all(inr[res.t < t_lost - 1e-3] == 1.0) and np.all(inr[res.t > t_lost + 1e-3] == 0.0)
    assert np.all(np.isfinite(res["sensor.e1"])) and np.all(np.isfinite(res["sensor.de1"]))
    l = res["sensor.l"]
    assert np.allclose(l, 6.0 + 0.5 * 9.8 * res.t**2, atol=1e-9)  # exact free fall (RK4 exact for t^2)
    assert np.allclose(res["sensor.margin_c"], 15.0 - l) and np.allclose(res["sensor.margin_a"], l - 2.0)


def test_sensor_e1_matches_controller_e1():
    """The same e1 (12) is measured by the sensor and used by the controller (same l_d, ...)."""
    res, err, _ = run_iv_a()
    for j in (1, 2):
        assert np.allclose(res[f"sensor{j}.e1"], res[f"ctrl{j}.e1"], atol=1e-12)


# -- metrics -----------------------------------------------------------------------------------------
def test_formation_summary_definitions():
    t = np.arange(0.0, 10.0 + 1e-9, 0.5)  # 21 samples, 0.5 s apart
    n = t.size
    e1 = np.zeros((n, 3))
    e1[:, 0] = np.where(t >= 8.0, 3.0, 1.0)
    e1[:, 1] = np.where(t >= 8.0, 4.0, 0.0)  # ||e1|| = 5 for t >= 8, 1 before
    l = np.linspace(3.0, 12.0, n)
    tau = np.tile([0.0, 3.0, 4.0], (n, 1))  # ||tau|| = 5
    q = np.zeros((n, 3))
    q[:, 0] = np.radians(30.0)
    q[5, 1] = np.radians(40.0)  # tilt arccos(cos30 cos40) = 48.44 deg at one sample
    sat = np.zeros(n)
    sat[[2, 3, 4, n - 1]] = 1.0  # three intervals, plus the last sample (not counted)
    cols = [("s.e1", e1), ("s.l", l), ("c.tau", tau), ("p.q", q), ("u.saturated", sat)]
    sigs, data, off = [], [], 0
    for path, a in cols:
        a2 = a.reshape(n, -1)
        sigs.append(SignalInfo(path, off, Port(path.split(".")[1], () if a.ndim == 1 else (a2.shape[1],), "1")))
        data.append(a2)
        off += a2.shape[1]
    res = Result(t, np.hstack(data), sigs)
    f = {"name": "R1", "sensor": "s", "controller": "c", "plant": "p", "saturation": "u", "r_a": 2.0, "r_c": 15.0}
    out = formation_summary(res, [f])["followers"]["R1"]
    assert out["rms_e1_ss"] == pytest.approx(5.0)
    assert out["rms_e1"] == pytest.approx(math.sqrt((5 * 25.0 + 16 * 1.0) / 21))
    assert out["l_min"] == 3.0 and out["l_max"] == 12.0 and out["safe"] is True
    assert out["rms_tau"] == pytest.approx(5.0)
    assert out["max_tilt_deg"] == pytest.approx(math.degrees(math.acos(math.cos(math.radians(30)) * math.cos(math.radians(40)))))
    assert out["thrust_saturated_s"] == pytest.approx(1.5)
    f2 = dict(f, r_c=11.0)
    assert formation_summary(res, [f2])["followers"]["R1"]["safe"] is False

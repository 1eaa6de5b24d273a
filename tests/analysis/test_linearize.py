"""quadform.analysis.linearize: the plant (1)-(2) at hover against its analytic linearization."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from quadform import Block
from quadform.analysis import Cut, linearize, operating_point
from quadform.analysis.differences import central_jacobian
from quadform.analysis.linearize import load
from quadform.errors import ParamError, SimulationError, Terminated
from quadform_blocks.plant import QuadrotorPlant

M, J, G = 4.34, np.array([0.082, 0.0845, 0.1377]), 9.8
PSI = 0.3  # a yaw that mixes the x and y rows of A


def plant_yaml(u: float = M * G, tau=(0, 0, 0), q0=(0, 0, PSI), dq0=(0, 0, 0), extra: str = "") -> str:
    """The plant alone, its inputs driven by constants (disturbances zero)."""
    return f"""
name: plant_alone
time: {{stop: 10.0, step: 0.001}}
blocks:
  thrust: {{type: constant, params: {{value: {u!r}, unit: N}}}}
  torque: {{type: constant, params: {{value: {list(map(float, tau))}, unit: N*m}}}}
  zero_d: {{type: constant, params: {{value: [0, 0, 0], unit: N}}}}
  zero_td: {{type: constant, params: {{value: [0, 0, 0], unit: N*m}}}}
  plant: {{type: quadrotor, params: {{p0: [1, 2, 3], q0: {list(map(float, q0))}, dq0: {list(map(float, dq0))}}}}}
{extra}
connections:
  - thrust.y -> plant.u
  - torque.y -> plant.tau
  - zero_d.y -> plant.d
  - zero_td.y -> plant.tau_d
"""


def analytic_hover(psi: float) -> tuple[np.ndarray, np.ndarray]:
    """A, B of (1)-(2) at hover (phi = theta = 0, q' = 0, u = m g), by hand.

    p' = v; v' = R(q) u/m - G with R = [s_psi s_phi + c_psi s_theta c_phi, s_psi s_theta c_phi -
    c_psi s_phi, c_theta c_phi]: dR/dphi = [s_psi, -c_psi, 0], dR/dtheta = [c_psi, s_psi, 0],
    dR/dpsi = 0 at phi = theta = 0, times u/m = g; dv'/du = R/m = [0, 0, 1/m].
    q'' = J^-1 (C(q') + tau): C is bilinear in q' (zero at q' = 0 with zero gradient), dq''/dtau = J^-1.
    """
    A = np.zeros((12, 12))
    A[0:3, 3:6] = np.eye(3)
    A[6:9, 9:12] = np.eye(3)
    A[3:6, 6] = G * np.array([math.sin(psi), -math.cos(psi), 0.0])
    A[3:6, 7] = G * np.array([math.cos(psi), math.sin(psi), 0.0])
    B = np.zeros((12, 4))
    B[5, 0] = 1 / M
    B[9:12, 1:4] = np.diag(1 / J)
    return A, B


def test_hover_equals_analytic_linearization():
    sys = linearize(plant_yaml(), inputs=["plant.u", "plant.tau"], outputs=["plant.p", "plant.q"])
    A, B = analytic_hover(PSI)
    # central differences with h = eps^(1/3) max(1,|z|) ~ 6e-6: truncation h^2 |f'''| / 6 ~ 6e-11
    # (|f'''| <= g ~ 10 for the trigonometric entries), rounding eps |f| / h ~ 4e-10 (|f| ~ 10): 1e-8 holds
    np.testing.assert_allclose(sys.A, A, rtol=0, atol=1e-8)
    np.testing.assert_allclose(sys.B, B, rtol=0, atol=1e-8)
    C = np.zeros((6, 12))
    C[0:3, 0:3] = np.eye(3)
    C[3:6, 6:9] = np.eye(3)
    np.testing.assert_allclose(sys.C, C, rtol=0, atol=1e-8)
    np.testing.assert_allclose(sys.D, 0, atol=1e-8)
    assert sys.state_labels[3] == "plant.vx" and sys.state_labels[6] == "plant.phi"
    assert sys.input_labels == ["plant.u", "plant.tau[0]", "plant.tau[1]", "plant.tau[2]"]
    assert sys.output_labels[:3] == ["plant.p[0]", "plant.p[1]", "plant.p[2]"] and sys.find_input("plant.tau[1]") == 2
    # the known structure of the hover model: 12 poles at 0 (a chain of integrators)
    assert np.abs(np.linalg.eigvals(sys.A)).max() < 1e-6


def test_hover_against_finite_differences_of_the_block_with_another_step():
    """A second, independent difference: the block's own derivatives, step 1e-4 (not through the engine)."""
    sys = linearize(plant_yaml(), inputs=["plant.u", "plant.tau", "plant.d", "plant.tau_d"])
    plant = QuadrotorPlant("plant", q0=[0, 0, PSI])
    x0 = np.concatenate([[1, 2, 3], [0, 0, 0], [0, 0, PSI], [0, 0, 0]]).astype(float)
    z0 = np.concatenate([x0, [M * G], np.zeros(9)])

    def f(z: np.ndarray) -> np.ndarray:
        return plant.derivatives(0.0, z[:12], (np.float64(z[12]), z[13:16], z[16:19], z[19:22]), plant.p)

    Jac = central_jacobian(f, z0, 1e-4)
    # step 1e-4: truncation h^2 |f'''| / 6 ~ 2e-8 for |f'''| ~ g; both estimates meet within 1e-7
    np.testing.assert_allclose(sys.A, Jac[:, :12], rtol=0, atol=1e-7)
    np.testing.assert_allclose(sys.B, Jac[:, 12:], rtol=0, atol=1e-7)
    assert np.abs(sys.B[3:6, 4:7] - np.eye(3) / M).max() < 1e-8  # d enters as d/m


def test_off_hover_coriolis_terms_match_block_differences():
    """Away from hover (rates and tilt nonzero) the Coriolis entries appear and still agree."""
    cut_target = plant_yaml(u=50.0, q0=(0.2, -0.1, 0.4), dq0=(0.5, -0.3, 0.8))
    sys = linearize(cut_target, inputs=["plant.u", "plant.tau"])
    plant = QuadrotorPlant("plant")
    x0 = np.concatenate([[1, 2, 3], [0, 0, 0], [0.2, -0.1, 0.4], [0.5, -0.3, 0.8]])
    z0 = np.concatenate([x0, [50.0], np.zeros(3)])
    zero = np.zeros(3)
    Jac = central_jacobian(lambda z: plant.derivatives(0.0, z[:12], (np.float64(z[12]), z[13:16], zero, zero), plant.p), z0, 1e-4)
    np.testing.assert_allclose(sys.A, Jac[:, :12], rtol=0, atol=1e-7)
    Jx, Jy, Jz = J
    assert sys.A[9, 11] == pytest.approx((Jy - Jz) * -0.3 / Jx, abs=1e-8)  # d phi''/d psi' = (Jy - Jz) theta' / Jx


def test_at_time_runs_the_scenario_to_t():
    """--at T: the state after T s (constant thrust above m g: z = 3 + (u/m - g) T^2 / 2)."""
    built, opt = load(plant_yaml(u=M * G + M * 1.0))  # 1 m/s^2 upwards
    cut = Cut(built, ["plant.u"], ["plant.v"])
    op = operating_point(cut, opt, at=2.0)
    assert op.value("plant.z") == pytest.approx(3 + 0.5 * 1.0 * 4.0, abs=1e-9)
    assert op.value("plant.vz") == pytest.approx(2.0, abs=1e-9)
    assert op.value("plant.u") == pytest.approx(M * G + M, abs=1e-12)  # the cut input at its driver's value


def test_block_alone_linearizes_every_port():
    sys = linearize(plant_yaml(), block="plant")
    assert sys.ninputs == 10 and sys.noutputs == 12 and sys.nstates == 12
    np.testing.assert_allclose(sys.C, np.eye(12), atol=1e-8)


def test_unknown_ports_and_blocks_are_named():
    with pytest.raises(ParamError, match=r"input 'plant\.w': block 'plant' has no input port 'w'; its inputs are: u, tau, d, tau_d"):
        linearize(plant_yaml(), inputs=["plant.w"])
    with pytest.raises(ParamError, match=r"output 'plant\.zz': block 'plant' has no output port 'zz'"):
        linearize(plant_yaml(), inputs=["plant.u"], outputs=["plant.zz"])
    with pytest.raises(ParamError, match=r"no block 'nope'"):
        linearize(plant_yaml(), inputs=["nope.u"])


def test_discrete_block_is_refused_by_name():
    text = plant_yaml().replace("thrust: {type: constant,", "thrust: {sample_time: 0.01, type: constant,")
    with pytest.raises(ParamError, match=r"block 'thrust' is discrete \(sample time 0\.01 s\): only continuous-time"):
        linearize(text, inputs=["plant.u"])


def test_a_saturation_at_its_bound_is_reported_as_a_kink():
    """F = F_max: the one-sided slopes of v_z' in F are 1/m and 0; the central difference is their mean."""
    text = plant_yaml().replace("thrust.y -> plant.u", "thrust.y -> sat.F\n  - sat.u -> plant.u").replace(
        "  plant: {type: quadrotor", "  sat: {type: thrust_saturation, params: {F_min: 20, F_max: 100}}\n  plant: {type: quadrotor")
    text = text.replace(f"value: {M * G!r}", "value: 100.0")
    with pytest.warns(UserWarning, match=r"sat\.F: not differentiable here \(one-sided slopes of d/dt plant\.vz: 0 and 0\.230415\)"):
        sys = linearize(text, inputs=["sat.F"])
    assert sys.B[5, 0] == pytest.approx(0.5 / M, abs=1e-8)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # smooth: no warning
        linearize(text.replace("value: 100.0", "value: 60.0"), inputs=["sat.F"])


def test_closed_loop_pd_hover_has_the_analytic_poles():
    """The PD loop of blocks/pd.py at hover (p = p_ref, at rest), no inputs cut: z has s^2 + kd s + kp,
    yaw s^2 + kdq s + kq, and x, y each the cascade s^4 + kdq s^3 + kq s^2 + kq kd s + kq kp."""
    text = """
name: pd_loop
time: {stop: 1.0, step: 0.001}
blocks:
  ref: {type: constant, params: {value: [1, 2, 3], unit: m}}
  ctrl: {type: pd_hover}
  sat: {type: thrust_saturation, params: {F_min: 20, F_max: 100}}
  plant: {type: quadrotor, params: {p0: [1, 2, 3]}}
  zero_d: {type: constant, params: {value: [0, 0, 0], unit: N}}
  zero_td: {type: constant, params: {value: [0, 0, 0], unit: N*m}}
connections:
  - ref.y -> ctrl.p_ref
  - plant.p -> ctrl.p
  - plant.v -> ctrl.v
  - plant.q -> ctrl.q
  - plant.dq -> ctrl.dq
  - ctrl.F -> sat.F
  - sat.u -> plant.u
  - ctrl.tau -> plant.tau
  - zero_d.y -> plant.d
  - zero_td.y -> plant.tau_d
"""
    sys = linearize(text, outputs=["plant.p"])
    assert sys.ninputs == 0 and sys.nstates == 12
    kp, kd, kq, kdq = (2.0, 4.0), (2.5, 4.0), (60.0, 20.0), (14.0, 8.0)  # (x/y, z) and (roll/pitch, yaw) gains
    xy = np.roots([1, kdq[0], kq[0], kq[0] * kd[0], kq[0] * kp[0]])
    expect = np.concatenate([xy, xy, np.roots([1, kd[1], kp[1]]), np.roots([1, kdq[1], kq[1]])])
    got = np.linalg.eigvals(sys.A)
    # z's double pole at -2 moves by ~sqrt(|dA|) ~ sqrt(1e-10) = 1e-5 under the differences' error
    left = list(got)
    for e in expect:  # each analytic pole matched to the nearest computed one not yet used
        k = int(np.argmin([abs(g - e) for g in left]))
        assert abs(left.pop(k) - e) < 1e-4, (e, got)
    assert got.real.max() < 0


class Stopper(Block):
    """x' = 1 that asks the run to end once t passes 0.5 s (from its derivatives)."""

    def setup(self, p) -> None:
        self.add_output("y", (), "1", depends=())
        self.declare_state([0.0], ["x"])

    def output(self, t, x, u, p):
        return (x[0],)

    def derivatives(self, t, x, u, p):
        if 0.5 < t < 0.6:
            raise Terminated("enough", t)
        return np.ones(1)


def test_at_after_a_terminated_run_is_an_error():
    text = "name: stop\ntime: {stop: 2.0, step: 0.01}\nblocks:\n  s: {type: 'tests.analysis.test_linearize:Stopper'}\n"
    sys = linearize(text, at=0.4, outputs=["s.y"])  # one state, no input, one output: B and D are (1, 0)
    assert sys.A.shape == (1, 1) and sys.B.shape == (1, 0) and sys.D.shape == (1, 0) and sys.ninputs == 0
    assert sys.C[0, 0] == pytest.approx(1.0) and sys.state_labels == ["s.x"]
    with pytest.raises(SimulationError, match=r"^--at 1\.0: block 's' ended the run at t = 0\.5\d* s \(enough\), before the operating point$"):
        linearize(text, at=1.0, outputs=["s.y"])


def test_the_api_is_also_at_the_top_level():
    import quadform
    import quadform.analysis

    assert quadform.linearize is quadform.analysis.linearize and quadform.trim is quadform.analysis.trim

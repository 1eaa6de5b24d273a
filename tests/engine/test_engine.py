"""The engine: RK4 order, solve_ivp, discrete hits, subsystems, wiring errors, NaN detection."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

import quadform
from quadform import Block, BuildError, Diagram, Param, SimulationError, Simulator, SolverOptions
from quadform.errors import ParamError
from quadform.stdblocks import Constant, Gain, StateSpace, Sum

# a lightly damped oscillator plus a real pole: x' = A x
A = np.array([[0.0, 1.0, 0.0], [-4.0, -0.4, 0.0], [0.0, 0.0, -1.5]])
X0 = [1.0, 0.0, 2.0]


def lti_run(dt: float, method: str = "rk4", **kw) -> quadform.Result:
    d = Diagram("lti")
    d.add(StateSpace("sys", A=A.tolist(), B=[[0.0], [0.0], [0.0]], C=np.eye(3).tolist(), x0=X0))
    d.add(Constant("u", value=[0.0]))
    d.connect("u.y", "sys.u")
    return Simulator(d.build(), SolverOptions(t_stop=2.0, dt=dt, method=method, **kw)).run()


def test_rk4_is_fourth_order_against_expm():
    exact = expm(A * 2.0) @ X0
    errs = [np.abs(lti_run(dt)["sys.y"][-1] - exact).max() for dt in (0.04, 0.02, 0.01)]
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    # global error of RK4 is O(h^4): halving h divides it by 2^4 = 16 (asymptotically)
    assert all(14.0 < r < 18.0 for r in ratios), (errs, ratios)
    assert errs[-1] < 1e-7


def test_rk4_trajectory_against_expm_everywhere():
    res = lti_run(1e-3)
    exact = np.array([expm(A * t) @ X0 for t in res.t[::100]])
    # local error ~ h^5 |A|^5 / 120 per step; over 2000 steps this stays below 1e-11
    assert np.abs(res["sys.y"][::100] - exact).max() < 1e-11


def test_solve_ivp_option_matches_exact_solution():
    res = lti_run(1e-2, method="solve_ivp", rtol=1e-10, atol=1e-12, ivp_method="DOP853")
    exact = np.array([expm(A * t) @ X0 for t in res.t])
    assert np.abs(res["sys.y"] - exact).max() < 1e-8


class Counter(Block):
    """Discrete block: counts its sample hits, output = count (held between hits)."""

    type_name = "test_counter"
    params = (Param("T", "float", 0.01, positive=True),)

    def setup(self, p):
        self.add_input("u", (), "s")
        self.add_output("n", (), "1", depends=())
        self.add_output("u_held", (), "s", depends=("u",))
        self.declare_state([0.0, 0.0], ["n", "last_u"], sample_time=p.T)

    def output(self, t, x, u, p):
        return x[0], float(u[0])

    def update(self, t, x, u, p):
        return np.array([x[0] + 1.0, float(u[0])])


class Clock(Block):
    type_name = "test_clock"

    def setup(self, p):
        self.add_output("t", (), "s", depends=())

    def output(self, t, x, u, p):
        return (t,)


def test_discrete_block_updates_at_sample_hits_with_zero_order_hold():
    d = Diagram("disc")
    d.add(Clock("clk"))
    d.add(Counter("c", T=0.01))
    d.connect("clk.t", "c.u")
    res = Simulator(d.build(), SolverOptions(t_stop=0.1, dt=0.001)).run()
    t, n, held = res.t, res["c.n"], res["c.u_held"]
    # output at t is the number of hits strictly before t: floor(t / T) (+1 at t = 0 excluded)
    k = np.floor(t / 0.01 + 1e-9)
    assert np.array_equal(n, k)
    # u_held is the clock sampled at the last hit: a staircase, not the ramp
    assert np.allclose(held, 0.01 * k)
    assert np.abs(held - t).max() > 0.008


def test_sample_time_must_be_a_multiple_of_the_step():
    d = Diagram("disc")
    d.add(Clock("clk"))
    d.add(Counter("c", T=0.0025))
    d.connect("clk.t", "c.u")
    with pytest.raises(ParamError, match="'c'.*not a whole multiple"):
        Simulator(d.build(), SolverOptions(t_stop=0.1, dt=0.001))


HOVER = """
name: hover
time: {stop: 3.0, step: 0.001}
blocks:
  ref:   {type: constant, params: {value: [1.0, -1.0, 5.0], unit: m}}
  ctrl:  {type: pd_hover}
  sat:   {type: thrust_saturation}
  plant: {type: quadrotor, params: {p0: [0, 0, 1]}}
  d:     {type: disturbance}
  tau_d: {type: disturbance, params: {unit: N*m, omega: pi}}
connections:
  - ref.y -> ctrl.p_ref
  - plant.p -> ctrl.p
  - plant.v -> ctrl.v
  - plant.q -> ctrl.q
  - plant.dq -> ctrl.dq
  - ctrl.F -> sat.F
  - sat.u -> plant.u
  - ctrl.tau -> plant.tau
  - d.w -> plant.d
  - tau_d.w -> plant.tau_d
"""

HOVER_NESTED = """
name: hover_nested
time: {stop: 3.0, step: 0.001}
subsystems:
  airframe:
    inputs: {F: sat.F, tau: plant.tau}
    outputs: {p: plant.p, v: plant.v, q: plant.q, dq: plant.dq}
    blocks:
      sat:   {type: thrust_saturation}
      plant: {type: quadrotor}
      d:     {type: disturbance}
      tau_d: {type: disturbance, params: {unit: N*m, omega: pi}}
    connections: [sat.u -> plant.u, d.w -> plant.d, tau_d.w -> plant.tau_d]
  vehicle:
    inputs: {p_ref: ctrl.p_ref}
    outputs: {p: air.p}
    blocks:
      ctrl: {type: pd_hover}
      air:  {type: airframe}
    connections:
      - air.p -> ctrl.p
      - air.v -> ctrl.v
      - air.q -> ctrl.q
      - air.dq -> ctrl.dq
      - ctrl.F -> air.F
      - ctrl.tau -> air.tau
blocks:
  ref: {type: constant, params: {value: [1.0, -1.0, 5.0], unit: m}}
  v1:  {type: vehicle, params: {air.plant.p0: [0, 0, 1]}}
connections: [ref.y -> v1.p_ref]
"""


def test_subsystem_gives_the_same_trajectory_as_the_flat_diagram():
    flat = quadform.run(HOVER)
    nested = quadform.run(HOVER_NESTED)
    assert nested["v1.air.plant.p"].shape == flat["plant.p"].shape
    # same blocks, same arithmetic: identical up to the order of independent evaluations
    assert np.array_equal(nested["v1.air.plant.p"], flat["plant.p"])
    assert np.array_equal(nested["v1.p"], flat["plant.p"])  # exported output alias
    assert np.abs(flat["plant.p"][-1] - [1.0, -1.0, 5.0]).max() < 0.5  # and it did fly there


def test_a_diagram_object_is_usable_as_a_block_in_python():
    inner = Diagram("twice")
    inner.add(Gain("g1", k=2.0))
    inner.add(Gain("g2", k=2.0))
    inner.connect("g1.y", "g2.u")
    inner.expose_input("u", ["g1.u"])
    inner.expose_output("y", "g2.y")
    outer = Diagram("top")
    outer.add(Constant("c", value=1.5))
    outer.add(inner)
    outer.connect("c.y", "twice.u")
    res = Simulator(outer.build(), SolverOptions(t_stop=0.01, dt=0.001)).run()
    assert np.all(res["twice.y"] == 6.0)
    assert [q.name for q in inner.inputs] == ["u"] and inner.outputs[0].unit == "1"


def test_algebraic_loop_is_reported_with_its_cycle():
    d = Diagram("loop")
    d.add(Constant("c", value=1.0))
    d.add(Sum("s", signs="++"))
    d.add(Gain("g", k=0.5))
    d.connect("c.y", "s.u1")
    d.connect("g.y", "s.u2")
    d.connect("s.y", "g.u")
    with pytest.raises(BuildError) as e:
        d.build()
    msg = str(e.value)
    assert msg.startswith("algebraic loop: ")
    assert "s.y -> g.u" in msg and "g.y -> s.u2" in msg


def test_loop_through_a_state_is_not_algebraic():
    # x' = -x closed through a gain: the state breaks the loop (no direct feedthrough).
    d = Diagram("ok")
    d.add(StateSpace("sys", A=[[0.0]], B=[[1.0]], C=[[1.0]], x0=[1.0]))
    d.add(Gain("g", k=[[-1.0]], size=1))
    d.connect("sys.y", "g.u")
    d.connect("g.y", "sys.u")
    res = Simulator(d.build(), SolverOptions(t_stop=1.0, dt=1e-3)).run()
    assert res["sys.y"][-1, 0] == pytest.approx(math.exp(-1.0), abs=1e-12)


def test_wiring_errors_name_both_ends():
    d = Diagram("bad")
    d.add(Constant("c", value=[1.0, 2.0], unit="m"))
    d.add(Gain("g", k=1.0, size=0, unit_in="m"))
    d.connect("c.y", "g.u")
    with pytest.raises(BuildError, match=r"shape mismatch: c\.y is vector\[2\] in m but g\.u expects scalar"):
        d.build()
    d = Diagram("bad")
    d.add(Constant("c", value=1.0, unit="m/s"))
    d.add(Gain("g", k=1.0, unit_in="m"))
    d.connect("c.y", "g.u")
    with pytest.raises(BuildError, match=r"unit mismatch: c\.y is in 'm/s' but g\.u expects 'm'"):
        d.build()


def test_unconnected_inputs_and_unknown_ports_are_named():
    d = Diagram("bad")
    d.add(Sum("s", signs="+-"))
    with pytest.raises(BuildError, match=r"unconnected inputs: s\.u1, s\.u2"):
        d.build()
    d.add(Constant("c", value=1.0))
    d.connect("c.y", "s.nope")
    with pytest.raises(BuildError, match=r"'s' has no input port 'nope'; its inputs are: u1, u2"):
        d.build()


class NanAfter(Block):
    type_name = "test_nan"

    def setup(self, p):
        self.add_output("y", (), "1", depends=())
        self.declare_state([1.0], ["blowup"])

    def output(self, t, x, u, p):
        return (x[0],)

    def derivatives(self, t, x, u, p):
        return np.array([math.nan if t >= 0.5 else 0.0])


def test_nan_in_a_state_is_detected_and_named():
    d = Diagram("nan")
    d.add(NanAfter("b"))
    with pytest.raises(SimulationError, match=r"t=0\.5\d* s: non-finite state b\.blowup") as e:
        Simulator(d.build(), SolverOptions(t_stop=1.0, dt=0.01)).run()
    partial = e.value.result
    # the last logged sample is the last finite one (t = 0.49); nothing non-finite is logged
    assert partial.t[-1] == pytest.approx(0.49) and np.all(np.isfinite(partial["b.y"]))


def test_sampled_controller_holds_its_outputs():
    text = HOVER.replace("ctrl:  {type: pd_hover}", "ctrl:  {type: pd_hover, sample_time: 0.01}")
    res = quadform.run(text)
    F = res["ctrl.F"]
    # held over each 10 ms period: values change only at multiples of 10 steps
    changes = np.flatnonzero(np.diff(F) != 0) + 1
    assert changes.size > 10 and np.all(changes % 10 == 0)
    cont = quadform.run(HOVER)
    # sampling at 100 Hz barely changes a loop whose bandwidth is ~ 2 Hz
    assert np.abs(res["plant.p"][-1] - cont["plant.p"][-1]).max() < 0.05

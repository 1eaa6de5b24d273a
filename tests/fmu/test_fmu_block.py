"""FmuBlock hosting the quadrotor FMU next to the native plant (1)-(2) + saturation (3).

Model Exchange: the engine's RK4 integrates the FMU's states with the same arithmetic as the
native block's, so the two agree to rounding (asserted: 1e-9).

Co-Simulation: inside the FMU the same RK4 with the same step runs, but the inputs are held over
each communication step (zero-order hold) while the native plant sees them at every RK4 stage.
Hence (i) CS equals the native plant driven by *sampled* inputs exactly, and (ii) against the
native plant with continuous inputs the difference is the ZOH error. Over one step
u_zoh - u = -u'(t_k)(s - t_k) + O(h^2), whose mean is -(h/2) u'(t_k): to first order the ZOH is a
delay of h/2. A delay h/2 of the inputs changes the velocity by at most (h/2) TV(u)/m (TV: total
variation over the run; u = u(F) and d), the rates by (h/2) TV(tau + tau_d)_i / J_i, and positions
and angles by at most T times those; the difference is O(h): halving h halves it, and
comparing with a native plant whose inputs are delayed by h/2 leaves only an O(h^2) rest.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from quadform import Diagram, Simulator, SolverOptions
from quadform.fmu.block import FmuBlock, FmuCoSimBlock
from quadform.fmu.build import build_fmus
from quadform.stdblocks import Constant
from quadform_blocks.plant import QuadrotorPlant
from quadform_blocks.saturation import ThrustSaturation
from tests.support.fmu import QUADROTOR_PORT_MAP, WAVES, closed_loop, fmu_vs_native

PORTS = ("p", "v", "q", "dq")
T = 3.0
M, J, F_MIN, F_MAX = 4.34, np.array([0.082, 0.0845, 0.1377]), 20.0, 100.0


@pytest.fixture(scope="session")
def fmus() -> dict[str, Path]:
    return {p.stem: p for p in build_fmus(models=["quadrotor"])}


def run(d: Diagram, t_stop: float = T, dt: float = 1e-3):
    return Simulator(d.build(), SolverOptions(t_stop=t_stop, dt=dt)).run()


def max_diff(r, a: str = "fmu", b: str = "plant") -> dict[str, float]:
    return {p: float(np.max(np.abs(r[f"{a}.{p}"] - r[f"{b}.{p}"]))) for p in PORTS}


def total_variation(f, t_stop: float = T, n: int = 300_001) -> float:
    t = np.linspace(0.0, t_stop, n)
    return float(np.sum(np.abs(np.diff(f(t)))))


def wave(name: str, i: int = 0):
    a, b, w = WAVES[name][1][i]
    return lambda t: a + b * np.sin(w * t)


@pytest.mark.parametrize("fmi", [2, 3])
def test_model_exchange_matches_native_plant(fmus, fmi):
    r = run(fmu_vs_native(fmus[f"quadrotor_fmi{fmi}"], "me"))
    diff = max_diff(r)
    assert max(diff.values()) < 1e-9, diff
    # the inputs were nontrivial: the airframe tumbles and the thrust saturated both ways
    assert np.ptp(r["plant.q"], axis=0).min() > 0.05
    assert r["sat.saturated"].max() == 1.0 and (r["F_src.y"] < F_MIN).any() and (r["F_src.y"] > F_MAX).any()


@pytest.mark.parametrize("fmi", [2, 3])
def test_co_simulation_equals_native_plant_with_sampled_inputs(fmus, fmi):
    """(i): same RK4, same step, inputs held: identical to the native plant fed by ZOH inputs."""
    r = run(fmu_vs_native(fmus[f"quadrotor_fmi{fmi}"], "cs", native_sample_time=1e-3))
    diff = max_diff(r)
    assert max(diff.values()) < 1e-12, diff


@pytest.mark.parametrize("fmi", [2, 3])
def test_co_simulation_differs_by_the_zero_order_hold(fmus, fmi):
    """(ii): within the first-order ZOH bound, O(h), and explained by a delay of h/2."""
    path = fmus[f"quadrotor_fmi{fmi}"]
    tv_u = total_variation(lambda t: np.clip(wave("F")(t), F_MIN, F_MAX))
    tv_d = max(total_variation(wave("d", i)) for i in range(3))
    tv_tau = [total_variation(lambda t, i=i: wave("tau", i)(t) + wave("tau_d", i)(t)) for i in range(3)]
    errors = {}
    for h in (1e-3, 5e-4):
        d = fmu_vs_native(path, "cs", parameters={"cs_step": h})
        diff = max_diff(run(d, dt=h))
        dv = h / 2 * (tv_u + tv_d) / M
        ddq = h / 2 * max(tv / j for tv, j in zip(tv_tau, J))
        bound = {"v": dv, "p": T * dv, "dq": ddq, "q": T * ddq}
        for port in PORTS:
            assert diff[port] <= bound[port], (h, port, diff[port], bound[port])
        assert diff["v"] > 1e-3 * bound["v"]  # ... and it is really there (not a zero by accident)
        delayed = max_diff(run(fmu_vs_native(path, "cs", parameters={"cs_step": h}, native_delay=h / 2), dt=h))
        for port in PORTS:
            assert delayed[port] < 0.01 * diff[port], (h, port, delayed[port], diff[port])
        errors[h] = diff
    for port in PORTS:
        ratio = errors[1e-3][port] / errors[5e-4][port]
        assert 1.8 < ratio < 2.2, (port, ratio)


@pytest.mark.parametrize("fmi", [2, 3])
def test_closed_loop(fmus, fmi):
    path = fmus[f"quadrotor_fmi{fmi}"]
    native = run(closed_loop("native"), t_stop=4.0)
    me = run(closed_loop("fmu", path, "me"), t_stop=4.0)
    for port in PORTS:
        np.testing.assert_allclose(me[f"plant.{port}"], native[f"plant.{port}"], rtol=0, atol=1e-9)
    assert abs(native["plant.p"][-1, 2] - 1.0) < 0.05 and abs(native["plant.p"][0, 2]) < 1e-12  # it hovers at z_ref
    errs = []
    for h in (1e-3, 5e-4):
        nat = run(closed_loop("native"), t_stop=4.0, dt=h)
        cs = run(closed_loop("fmu", path, "cs"), t_stop=4.0, dt=h)
        errs.append(max(float(np.max(np.abs(cs[f"plant.{p}"] - nat[f"plant.{p}"]))) for p in PORTS))
    assert errs[0] < 5e-3 and 1.8 < errs[0] / errs[1] < 2.2, errs


def test_ports_units_and_feedthrough(fmus):
    me = FmuBlock("me", path=str(fmus["quadrotor_fmi2"]), port_map=QUADROTOR_PORT_MAP)
    native = QuadrotorPlant("native")
    assert [(q.name, q.shape, q.unit) for q in me.outputs] == [(q.name, q.shape, q.unit) for q in native.outputs]
    assert [(q.name, q.shape, q.unit) for q in me.inputs] == [("F", (), "N"), ("tau", (3,), "N*m"), ("d", (3,), "N"),
                                                              ("tau_d", (3,), "N*m")]
    assert all(me.depends_on(q.name) == () for q in me.outputs)  # states: no direct feedthrough
    assert me.n_states == 12 and me.state_names[:3] == ["x", "y", "z"]
    cs = FmuBlock("cs", path=str(fmus["quadrotor_fmi3"]), kind="cs", port_map=QUADROTOR_PORT_MAP, step=2e-3)
    assert isinstance(cs, FmuCoSimBlock) and cs.n_states == 0 and cs.sample_time == 2e-3
    assert not isinstance(me, FmuCoSimBlock)


def test_default_ports_are_one_per_variable(fmus):
    b = FmuBlock("q", path=str(fmus["quadrotor_fmi3"]))
    assert [q.name for q in b.inputs] == ["F", "tau_1", "tau_2", "tau_3", "d_1", "d_2", "d_3", "tau_d_1", "tau_d_2", "tau_d_3"]
    assert [q.name for q in b.outputs][:4] == ["x", "y", "z", "vx"] and len(b.outputs) == 12
    assert {q.unit for q in b.outputs} == {"m", "m/s", "rad", "rad/s"}
    assert all(q.shape == () for q in b.inputs + b.outputs)


def test_initial_state_and_parameters_come_from_the_fmu(fmus):
    b = FmuBlock("q", path=str(fmus["quadrotor_fmi2"]), port_map=QUADROTOR_PORT_MAP,
                 parameters={"x0": 1.5, "psi0": 0.3, "m": 5.0})
    assert b.x0[0] == 1.5 and b.x0[8] == 0.3 and np.count_nonzero(b.x0) == 2
    d = Diagram("drop")
    d.add(b)
    d.add(Constant("F", value=0.0, unit="N"))  # saturates to F_min = 20 N
    d.add(Constant("z3", value=[0.0, 0.0, 0.0], unit="N*m"))
    d.add(Constant("n3", value=[0.0, 0.0, 0.0], unit="N"))
    for a, c in (("F.y", "q.F"), ("z3.y", "q.tau"), ("n3.y", "q.d"), ("z3.y", "q.tau_d")):
        d.connect(a, c)
    r = run(d, t_stop=1.0)
    assert r["q.p"][-1, 2] == pytest.approx(0.5 * (20.0 / 5.0 - 9.8), rel=1e-12)  # m = 5 kg was applied


def test_several_instances_are_independent_and_runs_repeat(fmus):
    """Two blocks on one FMU file (each its own instance) and two runs of one built diagram."""
    path = fmus["quadrotor_fmi2"]
    d = Diagram("two")
    src = {}
    for name, (unit, terms) in WAVES.items():
        from tests.support.fmu import Wave

        d.add(Wave(f"{name}_src", terms=terms, unit=unit))
        src[name] = f"{name}_src.y"
    for k, kind in enumerate(("me", "cs")):
        d.add(FmuBlock(f"fmu{k}", path=str(path), kind=kind, port_map=QUADROTOR_PORT_MAP, parameters={"y0": float(k + 1)}))
        for name in WAVES:
            d.connect(src[name], f"fmu{k}.{name}")
    d.add(ThrustSaturation("sat"))
    d.add(QuadrotorPlant("plant", p0=[0.0, 1.0, 0.0]))
    d.connect(src["F"], "sat.F")
    d.connect("sat.u", "plant.u")
    for name in ("tau", "d", "tau_d"):
        d.connect(src[name], f"plant.{name}")
    built = d.build()
    r1 = Simulator(built, SolverOptions(t_stop=1.0, dt=1e-3)).run()
    r2 = Simulator(built, SolverOptions(t_stop=1.0, dt=1e-3)).run()
    assert r1["fmu0.p"][0, 1] == 1.0 and r1["fmu1.p"][0, 1] == 2.0
    np.testing.assert_allclose(r1["fmu0.p"], r1["plant.p"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(r1["fmu1.p"][:, [0, 2]], r1["fmu0.p"][:, [0, 2]], rtol=0, atol=5e-3)
    for name in ("fmu0.p", "fmu1.q", "plant.v"):
        assert np.array_equal(r1[name], r2[name])
    for k in range(2):
        assert built.block(f"fmu{k}")._fmu is None  # stop() freed the instance


def test_run_starting_later_than_zero(fmus):
    """start(t0) initialises the FMU at t0; Block.initialize hands its states to the engine."""
    d = fmu_vs_native(fmus["quadrotor_fmi2"], "me")
    r = Simulator(d.build(), SolverOptions(t_start=0.5, t_stop=1.5, dt=1e-3)).run()
    assert r.t[0] == 0.5
    diff = max_diff(r)
    assert max(diff.values()) < 1e-9, diff


def test_solve_ivp_integrates_the_fmu_too(fmus):
    d = fmu_vs_native(fmus["quadrotor_fmi3"], "me")
    r = Simulator(d.build(), SolverOptions(t_stop=1.0, dt=1e-2, method="solve_ivp", rtol=1e-10, atol=1e-12)).run()
    diff = max_diff(r)
    assert max(diff.values()) < 1e-6, diff

"""Model Exchange events of third-party-style FMUs (fmus/testmodels), on both engines and against
fmpy.simulate_fmu as the independent reference.

bouncingball: between bounces the motion is a quadratic in t, which one RK4 step integrates
exactly, so the bounce times and the apex heights depend on the event location only (bracket
width solver.event_tol = 1e-10 s by default: the velocity after a bounce is off by at most
g * 1e-10, relative ~2e-10, far inside the 1e-6 asked for).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from quadform import Block, Diagram, Param, Simulator, SolverOptions
from quadform.fmu.block import FmuBlock
from quadform.fmu.build import build_fmus
from quadform.kernel import Kernel, jitable

G, E, H0, V_MIN = 9.81, 0.7, 1.0, 0.1


@pytest.fixture(scope="module")
def fmus() -> dict[str, Path]:
    return {p.stem: p for p in build_fmus(models=["bouncingball", "stair"])}


def closed_form_bounces() -> list[tuple[float, float]]:
    """(time, speed after) of every bounce until the speed after falls below v_min (the ball rests)."""
    t1 = math.sqrt(2 * H0 / G)
    v = G * t1
    out, t = [], t1
    while True:
        v *= E
        out.append((t, v if v >= V_MIN else 0.0))
        if v < V_MIN:
            return out
        t += 2 * v / G


def ball_run(path: Path, engine: str, stop: float = 3.0, **params):
    d = Diagram("ball")
    d.add(FmuBlock("ball", path=str(path), kind="me", parameters=params or None))
    return Simulator(d.build(), SolverOptions(t_stop=stop, dt=1e-3, engine=engine)).run()


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_bounces_match_the_closed_form(fmus, fmi, engine):
    res = ball_run(fmus[f"bouncingball_fmi{fmi}"], engine)
    assert res.meta["engine"] == engine
    want = closed_form_bounces()
    assert len(want) == 11
    got = [e.t for e in res.events]
    assert len(got) == len(want)
    assert all(e.kinds == ("state",) and e.block == "ball" for e in res.events)
    np.testing.assert_allclose(got, [t for t, _ in want], rtol=0, atol=1e-8)
    h, v, t = res["ball.h"], res["ball.v"], res.t
    for n, ((t0, v_after), nxt) in enumerate(zip(want, want[1:] + [(3.0, 0.0)]), start=1):
        inside = np.flatnonzero((t > t0) & (t < nxt[0]))
        i = inside[len(inside) // 2]
        apex = h[i] + v[i] ** 2 / (2 * G)  # energy between bounces: h + v^2 / 2g
        assert apex == pytest.approx(v_after**2 / (2 * G), rel=1e-6, abs=1e-300)
        if v_after > 0:
            assert apex == pytest.approx(E ** (2 * n) * H0, rel=1e-6)
    assert h.min() >= 0.0 and (h[t > want[-1][0]] < 1e-300).all()  # rests on the floor at the end
    assert res.meta["events"]["count"] == 11


@pytest.mark.parametrize("fmi", [2, 3])
def test_engines_give_the_same_bits(fmus, fmi):
    a = ball_run(fmus[f"bouncingball_fmi{fmi}"], "python", stop=2.0)
    b = ball_run(fmus[f"bouncingball_fmi{fmi}"], "compiled", stop=2.0)
    assert b.meta["engine"] == "compiled"
    np.testing.assert_array_equal(a.data, b.data)
    assert [e.t for e in a.events] == [e.t for e in b.events]


def test_bounce_times_agree_with_fmpy(fmus):
    """fmpy's CVode locates the same bounces (its root finding and rtol 1e-10: agreement to 1e-6 s)."""
    from fmpy import simulate_fmu

    path = fmus["bouncingball_fmi2"]
    ref = simulate_fmu(str(path), fmi_type="ModelExchange", stop_time=2.0, output_interval=1e-3,
                       relative_tolerance=1e-10, output=["h", "v"])
    jumps = np.flatnonzero(np.diff(ref["v"]) > 1.0)  # v jumps up at a bounce
    t_ref = ref["time"][jumps]
    ours = [e.t for e in ball_run(path, "compiled", stop=2.0).events]
    assert len(ours) == len(t_ref) >= 4
    np.testing.assert_allclose(ours, t_ref, rtol=0, atol=1e-6)


def test_restitution_is_a_settable_parameter(fmus):
    res = ball_run(fmus["bouncingball_fmi3"], "compiled", stop=1.5, e=0.5)
    t1 = math.sqrt(2 * H0 / G)
    assert [e.t for e in res.events][:2] == pytest.approx([t1, t1 + 2 * 0.5 * G * t1 / G], abs=1e-8)


def stair_run(path: Path, engine: str, stop: float = 3.5, dt: float = 1e-3, **params):
    d = Diagram("stair")
    blk = d.add(FmuBlock("stair", path=str(path), kind="me", parameters=params or None))
    res = Simulator(d.build(), SolverOptions(t_stop=stop, dt=dt, engine=engine)).run()
    return res, blk


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_time_events_happen_at_their_time(fmus, fmi, engine):
    """stair announces t = 1, 2, 3 (nextEventTime); with dt = 0.03 they fall inside steps (1/0.03 = 33.3)."""
    res, _ = stair_run(fmus[f"stair_fmi{fmi}"], engine, dt=0.03, stop=3.6)
    assert res.meta["engine"] == engine
    time_events = [e.t for e in res.events if "time" in e.kinds]
    assert time_events == pytest.approx([1.0, 2.0, 3.0], abs=1e-12)


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_step_events_from_completed_integrator_step(fmus, fmi, engine):
    """completedIntegratorStep after each of the 1000 steps of 1 s; every 100th asks for event mode."""
    res, _ = stair_run(fmus[f"stair_fmi{fmi}"], engine, stop=1.0, event_every=100)
    steps = [e.t for e in res.events if "step" in e.kinds]
    assert steps == pytest.approx([0.1 * i for i in range(1, 11)], abs=1e-12)
    assert [e.t for e in res.events if "time" in e.kinds] == [1.0]  # t = 1 is also the first time event


def test_events_are_logged_to_mcap_and_read_back(fmus, tmp_path):
    """One JSON message per event on /quadform/events (read by the mcap package as a third-party
    reader), reloaded as result.events; the file is the same bytes run to run."""
    from mcap.reader import make_reader

    from quadform.mcaplog import McapSink, load_mcap

    paths = []
    for i in range(2):
        out = tmp_path / f"ball{i}.mcap"
        d = Diagram("ball")
        d.add(FmuBlock("ball", path=str(fmus["bouncingball_fmi2"]), kind="me"))
        res = Simulator(d.build(), SolverOptions(t_stop=1.5, dt=1e-3), sinks=[McapSink(out)]).run()
        paths.append(out)
    assert out.read_bytes() == paths[0].read_bytes()
    with open(out, "rb") as f:
        msgs = [(ch.topic, m.log_time, m.data) for _, ch, m in make_reader(f).iter_messages(topics=["/quadform/events"])]
    assert len(msgs) == len(res.events) == 2  # bounces at 0.45 s and 1.08 s
    assert [t for _, t, _ in msgs] == [round(e.t * 1e9) for e in res.events]
    back = load_mcap(out)
    assert [(e.t, e.block, e.kinds, e.indicators) for e in back.events] == \
        [(e.t, e.block, e.kinds, e.indicators) for e in res.events]


@jitable
def step_at_output(t, x, P, y):
    y[0] = P[2] if t >= P[0] else P[1]
    return 0


class StepAt(Block):
    """y = before for t < t_step, after from t_step on (a signal that jumps between grid points)."""

    type_name = "test_step_at"
    params = (Param("t_step", "float", 0.5, ""), Param("before", "float", 0.0, ""), Param("after", "float", 1.0, ""))

    def setup(self, p):
        self.add_output("y", (), "1", depends=())

    def output(self, t, x, u, p):
        return (p.after if t >= p.t_step else p.before,)

    def kernel(self):
        return Kernel((self.p.t_step, self.p.before, self.p.after), output=step_at_output)


def discrete_input_run(path: Path, engine: str):
    d = Diagram("discrete")
    d.add(StepAt("step", t_step=0.5004, before=-1.5, after=2.5))
    d.add(StepAt("cont", t_step=0.0, before=0.0, after=1.0))
    d.add(FmuBlock("dev", path=str(path), kind="me",
                   port_map={"inputs": {"u": "real_in", "ud": "real_discrete_in"}, "outputs": {"y": "real_out", "x": "x"}}))
    d.connect("cont.y", "dev.u")
    d.connect("step.y", "dev.ud")
    return Simulator(d.build(), SolverOptions(t_stop=1.0, dt=1e-3, engine=engine)).run()


@pytest.mark.parametrize("fmi", [2, 3])
def test_discrete_inputs_are_set_in_event_mode(fmi):
    """real_discrete_in (variability discrete) may only be set in initialization or event mode
    (fmi2SetReal refuses it in continuous-time mode): the host watches it at every grid point and
    sets it in event mode -- at t0 (its first value) and at the first grid point after it jumps."""
    path = build_fmus(models=["typesdemo"], fmi=str(fmi))[0]
    a, b = discrete_input_run(path, "python"), discrete_input_run(path, "compiled")
    assert b.meta["engine"] == "compiled"
    np.testing.assert_array_equal(a.data, b.data)
    t, y = a.t, a["dev.y"]
    assert [e.t for e in a.events] == pytest.approx([0.0, 0.501])
    assert all(e.kinds == ("step",) for e in a.events)
    np.testing.assert_array_equal(y[t < 0.5005], 1.0 - 1.5)  # real_in + real_discrete_in
    np.testing.assert_array_equal(y[t > 0.5005], 1.0 + 2.5)
    np.testing.assert_allclose(a["dev.x"], t, atol=1e-12)  # der(x) = real_in = 1


@pytest.mark.parametrize("fmi", [2, 3])
def test_terminate_simulation_in_event_mode_ends_the_run_cleanly(fmi):
    """stopper (ME): t_stop = 1.5 s is a time event whose event update sets terminateSimulation;
    the run ends there with outcome terminated (not an error), the row of t = 1.5 logged."""
    path = build_fmus(models=["stopper"], fmi=str(fmi))[0]
    runs = {}
    for engine in ("python", "compiled"):
        d = Diagram("stop")
        d.add(FmuBlock("stop", path=str(path), kind="me"))
        runs[engine] = r = Simulator(d.build(), SolverOptions(t_stop=3.0, dt=1e-3, engine=engine)).run()
        assert r.meta["engine"] == engine and r.error is None
        assert r.meta["outcome"] == "terminated" and r.meta["terminated_by"] == "stop"
        assert r.t[-1] == 1.5 and r.t.size == 1501
        assert [(e.t, e.kinds) for e in r.events] == [(1.5, ("time",))]
        np.testing.assert_allclose(r["stop.x"], r.t, rtol=0, atol=1e-12)  # x' = 1
    np.testing.assert_array_equal(runs["python"].data, runs["compiled"].data)

"""Mixed diagrams (issue 14): blocks without kernels run as Python calls from the compiled loop.

Every comparison runs one diagram through ``solver.engine`` auto (compiled, with the blocks
without kernels called back from the generated loop: ``quadform.compiled.PyCalls``) and python,
and requires the same bits (``np.array_equal``), the same events, errors and outcomes. The
Python-only blocks are defined here: subclasses of shipped blocks whose ``kernel()`` is None, and
small user blocks (continuous, discrete, sampled, co-simulation, with events, impure). Compiled
code is cached on disk ($QUADFORM_CACHE), so only a first session pays for compiling.
No timing assertions (the benchmark is tools/bench_mixed.py).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import quadform
from quadform import Block, CoSimBlock, Diagram, Param, SimulationError, Simulator, SolverOptions
from quadform.errors import Terminated
from quadform.sampled import sampled
from quadform.stdblocks import Constant
from tests.engine.test_compiled import hover_with_user_block
from tests.engine.test_events import Ball, Clock, Stepper


def same(a, b):
    """Equal, NaN equal to NaN (summaries hold NaN for undefined metrics)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and set(a) == set(b) and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def run_both(make, stop, dt=1e-3, **kw):
    """(mixed result or error, python result or error) of the diagram ``make()`` builds."""
    out = []
    for engine in ("auto", "python"):
        try:
            out.append(Simulator(make().build(), SolverOptions(t_stop=stop, dt=dt, engine=engine, **kw)).run())
        except SimulationError as e:
            out.append(e)
    return out


def assert_same_bits(rm, rp):
    assert rm.meta["engine"] == "compiled" and rp.meta["engine"] == "python"
    assert np.array_equal(rm.t, rp.t)
    assert rm.data.shape == rp.data.shape and np.array_equal(rm.data, rp.data)
    assert [e.as_dict() for e in rm.events] == [e.as_dict() for e in rp.events]


# -- the paper's Section IV-A with one controller in Python ------------------------------------
def python_only(cls):
    """A subclass of a shipped block without a kernel (its Python methods unchanged)."""
    return type(f"PythonOnly{cls.__name__}", (cls,), {"kernel": lambda self: None})


def iv_a(engine, stop, which="f1.ctrl", overrides=()):
    from quadform_blocks.proposed import ProposedController

    sc = quadform.load_scenario("paper_iv_a", [f"time.stop={stop}", f"solver.engine={engine}", *overrides])
    ctrl = dict(sc.built.blocks)[which]
    assert type(ctrl) is ProposedController
    ctrl.__class__ = python_only(ProposedController)
    return sc


def test_iv_a_with_one_python_controller_is_bit_identical_to_the_python_path():
    rm, rp = (quadform.run(iv_a(engine, 1.0)) for engine in ("auto", "python"))
    assert_same_bits(rm, rp)
    assert rm.meta["engine_python_blocks"] == {"f1.ctrl": "PythonOnlyProposedController has no kernel"}
    assert "engine_reason" not in rm.meta and "engine_python_blocks" not in rp.meta
    assert same(rm.summary, rp.summary)
    assert rm.summary["followers"]["R1"] and rm["f1.ctrl.tau"].shape == (101, 3)


def test_the_python_controller_losing_its_attitude_gives_the_python_error():
    """The literal law (guards: none) loses follower R2 at t = 1.45 s (README): raised by the
    Python-only controller's own check, called from the compiled loop."""
    errs = []
    for engine in ("auto", "python"):
        with pytest.raises(SimulationError) as info:
            quadform.run(iv_a(engine, 2.0, "f2.ctrl", ["f*.ctrl.guards=none"]))
        errs.append(info.value)
    em, ep = errs
    assert "block 'f2.ctrl' (proposed): attitude lost" in str(em)
    assert str(em) == str(ep) and em.t == ep.t and em.block == ep.block == "f2.ctrl"
    assert em.result.meta["engine"] == "compiled"
    assert np.array_equal(em.result.data, ep.result.data)


# -- a small diagram of native blocks, one without a kernel --------------------------------------
def test_a_user_block_in_the_hover_loop_runs_compiled_around_it():
    built = hover_with_user_block().build()
    sim = Simulator(built, SolverOptions(t_stop=0.5, dt=1e-3))
    assert sim.engine() == ("compiled", None)
    rm = sim.run()
    rp = Simulator(built, SolverOptions(t_stop=0.5, dt=1e-3, engine="python")).run()
    assert_same_bits(rm, rp)
    assert rm.meta["engine_python_blocks"] == {"g": "PlainGain has no kernel"}
    forced = Simulator(built, SolverOptions(t_stop=0.5, dt=1e-3, engine="compiled")).run()
    assert np.array_equal(forced.data, rm.data)


def test_the_mcap_log_does_not_depend_on_the_engine(tmp_path):
    pytest.importorskip("foxglove")
    from quadform.mcaplog import McapSink

    built = hover_with_user_block().build()
    paths = {}
    for engine in ("auto", "python"):
        paths[engine] = tmp_path / f"{engine}.mcap"
        res = Simulator(built, SolverOptions(t_stop=0.2, dt=1e-3, engine=engine), [McapSink(paths[engine])]).run()
        assert res.meta["engine"] == ("compiled" if engine == "auto" else "python")
    assert paths["auto"].read_bytes() == paths["python"].read_bytes()


# -- held blocks without kernels: discrete, sampled, co-simulation ------------------------------
class Accumulator(Block):
    """A discrete integrator x+ = x + T u (no kernel)."""

    type_name = "test_accumulator"
    params = (Param("T", "float", 0.01, "s"), Param("stop_at", "float", 1e9, "s"))

    def setup(self, p):
        self.add_input("u", (), "1")
        self.add_output("y", (), "1", depends=())
        self.declare_state([0.0], ["x"], sample_time=p.T)

    def output(self, t, x, u, p):
        return (x[0],)

    def update(self, t, x, u, p):
        if t >= p.stop_at:
            raise Terminated("enough", t)
        return x + p.T * float(u[0])


class Lag(Block):
    """x' = (u - x) / tau, y = x (no kernel); run sampled in the tests."""

    type_name = "test_lag"
    params = (Param("tau", "float", 0.1, "s"),)

    def setup(self, p):
        self.add_input("u", (), "1")
        self.add_output("y", (), "1", depends=())
        self.declare_state([0.0], ["x"])

    def output(self, t, x, u, p):
        return (x[0],)

    def derivatives(self, t, x, u, p):
        return np.array([(float(u[0]) - x[0]) / p.tau])


class Tank(CoSimBlock):
    """A co-simulation block without kernel: a leaky tank stepped by itself (impure)."""

    type_name = "test_tank"

    def setup(self, p):
        self.add_input("q", (), "1")
        self.add_output("level", (), "1", depends=())
        self.level = 0.0

    def start(self, t0):
        self.level = 0.0

    def output(self, t, x, u, p):
        return (self.level,)

    def do_step(self, t, h, u):
        self.level += h * (float(u[0]) - 0.5 * self.level)


class Plant(Block):
    """x'' = u - x' (no kernel): continuous state driven by the held blocks."""

    type_name = "test_plant"

    def setup(self, p):
        self.add_input("u", (), "1")
        self.add_output("x", (), "1", depends=())
        self.declare_state([0.0, 0.0], ["x", "v"])

    def output(self, t, x, u, p):
        return (x[0],)

    def derivatives(self, t, x, u, p):
        return np.array([x[1], float(u[0]) - x[1]])


def held_diagram(stop_at=1e9):
    d = Diagram("held")
    d.add(Constant("c", value=1.0, unit="1"))  # the one block with a kernel
    d.add(Accumulator("acc", stop_at=stop_at))
    d.add(sampled(Lag("lag"), 0.02))
    tank = Tank("tank")
    tank.sample_time = 0.005
    d.add(tank)
    d.add(Plant("plant"))
    for c in ("c.y -> acc.u", "acc.y -> lag.u", "lag.y -> tank.q", "tank.level -> plant.u"):
        d.connect(*(s.strip() for s in c.split("->")))
    return d


def test_discrete_sampled_and_cosimulation_blocks_without_kernels():
    rm, rp = run_both(held_diagram, 1.0)
    assert_same_bits(rm, rp)
    assert set(rm.meta["engine_python_blocks"]) == {"acc", "lag", "tank", "plant"}
    assert rm["tank.level"][-1] > 0 and rm["plant.x"][-1] > 0  # the chain moved


def test_a_termination_request_of_a_python_update_ends_the_run_where_python_does():
    rm, rp = run_both(lambda: held_diagram(stop_at=0.4), 1.0)
    assert_same_bits(rm, rp)
    for key in ("outcome", "terminated_by", "t_end", "terminate_time", "terminate_reason"):
        assert rm.meta[key] == rp.meta[key]
    assert rm.meta["outcome"] == "terminated" and rm.meta["terminated_by"] == "acc"


# -- failures --------------------------------------------------------------------------------
class Fragile(Block):
    """y = sqrt(1 - t): math domain error past t = 1 (no kernel)."""

    type_name = "test_fragile"

    def setup(self, p):
        self.add_input("u", (), "1")
        self.add_output("y", (), "1")

    def output(self, t, x, u, p):
        return (math.sqrt(1.0 - t) * float(u[0]),)


def fragile_diagram():
    d = Diagram("fragile")
    d.add(Constant("c", value=2.0, unit="1"))
    d.add(Fragile("f"))
    d.add(Plant("plant"))
    d.connect("c.y", "f.u")
    d.connect("f.y", "plant.u")
    return d


def test_an_exception_in_a_python_block_gives_the_python_error_and_partial_result():
    em, ep = run_both(fragile_diagram, 2.0)
    assert isinstance(em, SimulationError) and isinstance(ep, SimulationError)
    assert str(em) == str(ep) and "math domain error" in str(em) and em.t == ep.t
    assert em.result.meta["engine"] == "compiled" and em.result.meta["outcome"] == ep.result.meta["outcome"] == "failed"
    assert np.array_equal(em.result.data, ep.result.data) and em.result.t[-1] == pytest.approx(1.0)


# -- events in blocks without kernels --------------------------------------------------------
def events_diagram():
    d = Diagram("events")
    d.add(Ball("ball"))  # kernel
    d.add(python_only(Ball)("pyball", h0=0.7))  # indicators in Python
    d.add(Clock("clk", period=0.1003))  # time events
    d.add(Stepper("st"))  # step events, impure
    return d


def test_events_of_python_blocks_zero_crossings_time_and_step_events():
    rm, rp = run_both(events_diagram, 1.5)
    assert_same_bits(rm, rp)
    kinds = {(e.block, e.kinds) for e in rm.events}
    assert {("ball", ("state",)), ("pyball", ("state",)), ("clk", ("time",)), ("st", ("step",))} <= kinds
    assert rm.meta["events"] == rp.meta["events"]
    assert set(rm.meta["engine_python_blocks"]) == {"pyball", "clk", "st"}


def test_a_diagram_without_any_kernel_stays_on_the_python_path():
    d = Diagram("plain")
    d.add(Plant("plant"))
    d.add(Accumulator("acc"))
    d.connect("acc.y", "plant.u")
    d.connect("plant.x", "acc.u")
    res = Simulator(d.build(), SolverOptions(t_stop=0.1, dt=1e-3)).run()
    assert res.meta["engine"] == "python" and res.meta["engine_reason"] == "no block has a kernel (nothing to compile)"


def test_quadform_run_names_the_blocks_run_as_python_calls(tmp_path):
    from tests.support.cli import quadform

    scenario = tmp_path / "hover_user.yaml"
    scenario.write_text("extends: hover_pd\ntime: {stop: 0.2}\n"
                        "blocks:\n  g: {type: 'tests.engine.test_compiled:PlainGain'}\n"
                        "connections: {$delete: [ctrl.F -> sat.F], $append: [ctrl.F -> g.u, g.y -> sat.F]}\n")
    proc = quadform(["run", str(scenario)])
    assert proc.returncode == 0, proc.stderr
    assert "engine: compiled (Python calls: g)" in proc.stdout

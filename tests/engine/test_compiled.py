"""The compiled fast path (quadform/compiled.py) against the Python engine.

Every comparison runs one scenario through both engines (``solver.engine`` compiled / python)
and requires agreement to 1e-9 (in practice the two give the same bits: the kernels are the
functions the blocks' Python methods call). Horizons are shortened where the Python path is
slow: Section IV-A in Python takes ~1 s per simulated second, so 2 s (the transient, with the
guards and the saturation acting) stands for the 20 s run; the benchmark (tools/bench.py) runs
the full 20 s in both engines. Compilation is cached on disk ($QUADFORM_CACHE or
~/.cache/quadform), so only a first session pays for it. No timing assertions.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import quadform
from quadform import Block, Diagram, Param, ParamError, ScenarioError, SimulationError, Simulator, SolverOptions
from quadform.compiled import Plan, cache_dir, generated_source, why_not
from tests.support.paths import ROOT

IV_A = ROOT / "scenarios" / "paper_iv_a.yaml"
HOVER = ROOT / "scenarios" / "hover_pd.yaml"
TOL = 1e-9


def both(source, overrides=(), **run_kw):
    """(compiled result or error, python result or error) of one scenario."""
    out = []
    for engine in ("compiled", "python"):
        try:
            out.append(quadform.run(source, [*overrides, f"solver.engine={engine}"], **run_kw))
        except SimulationError as e:
            out.append(e)
    return out


def assert_same_result(rc, rp, tol=TOL):
    assert rc.meta["engine"] == "compiled" and rp.meta["engine"] == "python"
    assert rc.t.shape == rp.t.shape and np.array_equal(rc.t, rp.t)
    assert rc.data.shape == rp.data.shape
    np.testing.assert_allclose(rc.data, rp.data, rtol=0, atol=tol)


def assert_same_summary(a, b, tol=TOL):
    if isinstance(a, dict):
        assert set(a) == set(b)
        for k in a:
            assert_same_summary(a[k], b[k], tol)
    elif isinstance(a, float) and isinstance(b, float):
        assert a == pytest.approx(b, abs=tol, rel=tol) or (math.isnan(a) and math.isnan(b))
    else:
        assert a == b


# -- agreement -------------------------------------------------------------------------------
def test_iv_a_trajectories_and_metrics_agree_with_python():
    rc, rp = both(IV_A, ["time.stop=2"])
    assert_same_result(rc, rp)
    assert_same_summary(rc.summary, rp.summary)
    assert rc.summary["followers"]["R1"]["safe"] and rc.summary["followers"]["R2"]["safe"]
    assert rc.summary["t_end"] == 2.0


def test_hover_pd_agrees_with_python_over_the_full_run():
    rc, rp = both(HOVER)
    assert_same_result(rc, rp)
    assert rc["plant.p"][-1] == pytest.approx([1.0, -1.0, 5.0], abs=0.5)  # it flies (disturbed)


def test_sampled_controller_agrees_with_python():
    """A block with ``sample_time`` (zero-order hold, RK4 of its own between hits) compiles too."""
    text = HOVER.read_text().replace("ctrl:  {type: pd_hover}", "ctrl:  {type: pd_hover, sample_time: 0.005}")
    rc, rp = both(text, ["time.stop=2"])
    assert_same_result(rc, rp)


def test_sampled_stateful_controller_agrees_with_python():
    """The proposed controller (fused kernel, 38 states) run at 200 Hz: held outputs, RK4 update."""
    text = IV_A.read_text().replace("ctrl:   {type: proposed}", "ctrl:   {type: proposed, sample_time: 0.005}")
    rc, rp = both(text, ["time.stop=0.5"])
    assert_same_result(rc, rp)


# -- errors ----------------------------------------------------------------------------------
def assert_same_error(ec, ep):
    assert isinstance(ec, SimulationError) and isinstance(ep, SimulationError)
    assert str(ec) == str(ep)
    assert ec.t == ep.t and ec.block == ep.block
    assert_same_result(ec.result, ep.result)
    assert ec.result.error is ec


def test_range_violation_gives_the_python_error_and_partial_result():
    """ERRATA 4's printed form makes R2 lose its leader: the sensor stops the run (status 1 of
    its kernel, message from its Python method)."""
    ec, ep = both(IV_A, ["time.stop=1.5", "f2.ctrl.form=as_printed"])
    assert_same_error(ec, ep)
    assert "f2.sensor" in str(ec) and "leader lost" in str(ec)
    assert ec.result.summary["followers"]["R2"]["safe"] is False


def test_attitude_lost_gives_the_python_error():
    """The literal controller (guards off) loses R2's attitude: the controller's own error."""
    ec, ep = both(IV_A, ["time.stop=2", "f1.ctrl.guards=none", "f2.ctrl.guards=none"])
    assert_same_error(ec, ep)
    assert "f2.ctrl" in str(ec) and "attitude lost" in str(ec)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_divergence_gives_the_python_error():
    """An absurd attitude gain makes the state overflow. Python raises inside a block
    (math.sin(inf): 'math domain error') where numba only produces inf/NaN; the compiled path
    finds the non-finite state, replays the step in Python and reports the same error."""
    ec, ep = both(HOVER, ["time.stop=1", "ctrl.kq=1e300"])
    assert_same_error(ec, ep)
    assert ec.result.t.size > 0


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_non_finite_check_gives_the_python_message():
    ec, ep = both(HOVER, ["time.stop=1", "ctrl.kq=1e300", "ctrl.kp=1e300"])
    assert_same_error(ec, ep)


def test_interrupt_between_chunks_keeps_the_rows_so_far():
    sc = quadform.load_scenario(HOVER, ["time.stop=2"])
    calls = []

    def progress(t):
        calls.append(t)
        if t >= 1.0:
            raise KeyboardInterrupt

    with pytest.raises(SimulationError, match="interrupted") as info:
        sc.simulator().run(sc.meta, progress=progress)
    res = info.value.result
    assert res.meta["engine"] == "compiled"
    assert 1.0 <= res.t[-1] < 2.0 and calls[-1] >= 1.0  # stopped between two chunks, rows up to there kept
    np.testing.assert_allclose(np.diff(res.t), 0.01)
    full = quadform.run(HOVER, ["time.stop=2"])
    np.testing.assert_array_equal(res.data, full.data[:res.t.size])


# -- logging ---------------------------------------------------------------------------------
def test_mcap_log_is_byte_identical_to_the_python_log(tmp_path):
    pytest.importorskip("foxglove")
    paths = {}
    for engine in ("compiled", "python"):
        paths[engine] = tmp_path / f"{engine}.mcap"
        res = quadform.run(IV_A, ["time.stop=1", f"solver.engine={engine}"], out=paths[engine])
        assert res.meta["engine"] == engine
    assert paths["compiled"].read_bytes() == paths["python"].read_bytes()
    from quadform.mcaplog.reader import load_mcap

    log = load_mcap(paths["compiled"])
    assert log is not None


# -- choice of engine, fallback, cache ----------------------------------------------------------
class PlainGain(Block):
    """A user's block without a kernel."""

    type_name = "plain_gain"
    params = (Param("k", "float", 1.0),)

    def setup(self, p):
        self.add_input("u", (), "N")
        self.add_output("y", (), "N")

    def output(self, t, x, u, p):
        return (p.k * float(u[0]),)


def hover_with_user_block() -> Diagram:
    from quadform.stdblocks import Constant
    from quadform_blocks.disturbance import Disturbance
    from quadform_blocks.pd import PDPositionController
    from quadform_blocks.plant import QuadrotorPlant
    from quadform_blocks.saturation import ThrustSaturation

    d = Diagram("hover_user")
    for b in (Constant("ref", value=[1.0, -1.0, 5.0], unit="m"), PDPositionController("ctrl"), PlainGain("g"),
              ThrustSaturation("sat"), QuadrotorPlant("plant"), Disturbance("d"), Disturbance("tau_d", unit="N*m", omega=math.pi)):
        d.add(b)
    for c in ("ref.y -> ctrl.p_ref", "plant.p -> ctrl.p", "plant.v -> ctrl.v", "plant.q -> ctrl.q", "plant.dq -> ctrl.dq",
              "ctrl.F -> g.u", "g.y -> sat.F", "sat.u -> plant.u", "ctrl.tau -> plant.tau", "d.w -> plant.d", "tau_d.w -> plant.tau_d"):
        src, dst = (s.strip() for s in c.split("->"))
        d.connect(src, dst)
    return d


def test_user_block_without_kernel_runs_as_a_python_call_from_the_compiled_loop():
    """(tests/engine/test_mixed.py compares such runs with the Python path bit for bit.)"""
    built = hover_with_user_block().build()
    sim = Simulator(built, SolverOptions(t_stop=0.2, dt=1e-3))
    assert why_not(sim) is None
    res = sim.run()
    assert res.meta["engine"] == "compiled" and res.meta["engine_python_blocks"] == {"g": "PlainGain has no kernel"}
    ref = quadform.run(HOVER, ["time.stop=0.2", "log.every=0.001"])
    assert ref.meta["engine"] == "compiled"
    np.testing.assert_allclose(res["plant.p"], ref["plant.p"], atol=TOL)  # k = 1: the same loop
    with pytest.raises(ParamError, match="engine 'compiled' requested but no block has a kernel"):
        from quadform.stdblocks import Gain, StateSpace

        d = Diagram("no_kernel")
        d.add(StateSpace("sys", A=[[0.0]], B=[[1.0]], C=[[1.0]], x0=[1.0]))
        d.add(Gain("g", k=[[-1.0]], size=1))
        d.connect("sys.y", "g.u")
        d.connect("g.y", "sys.u")
        Simulator(d.build(), SolverOptions(t_stop=0.2, dt=1e-3, engine="compiled")).run()


def test_engine_option_in_yaml():
    assert quadform.run(HOVER, ["time.stop=0.01", "solver.engine=python"]).meta["engine"] == "python"
    assert quadform.run(HOVER, ["time.stop=0.01"]).meta["engine"] == "compiled"  # auto
    res = quadform.run(HOVER, ["time.stop=0.01", "solver.method=solve_ivp"])
    assert res.meta["engine"] == "python" and "solve_ivp" in res.meta["engine_reason"]
    with pytest.raises(ScenarioError, match="solver.engine"):
        quadform.load_scenario(HOVER, ["solver.engine=fast"])


def test_schema_knows_the_engine():
    from quadform.formats import scenario_schema

    schema = scenario_schema()
    assert schema["properties"]["solver"]["properties"]["engine"]["enum"] == ["auto", "compiled", "python"]


def test_generated_code_lives_in_the_cache_dir():
    sc = quadform.load_scenario(HOVER, ["time.stop=0.01"])
    res = sc.simulator().run(sc.meta)
    path = Path(res.meta["engine_cache"])
    assert path.parent == cache_dir() and path.name.startswith("qf_") and path.suffix == ".py"
    src = path.read_text()
    assert src == generated_source(sc.simulator()) and "def chunk(" in src
    # the blocks' calls are rows of the schedule, not lines: the source names no block (quadform.schedule)
    assert "plant" not in src and "ctrl" not in src
    assert {"plant", "ctrl"} <= set(Plan(sc.simulator()).schedule.paths)
    # numba's machine code beside it, its index named by the content-based key (kernelcache.cache_for)
    assert list((path.parent / "__pycache__").glob(f"{path.stem}.chunk-*.nbi"))


def test_parameters_do_not_change_the_generated_code():
    a = generated_source(quadform.load_scenario(HOVER).simulator())
    b = generated_source(quadform.load_scenario(HOVER, ["ctrl.kp=3", "plant.m=5"]).simulator())
    assert a == b


def test_borrowed_arrays_are_the_same_memory_without_a_reference_count():
    """quadform.borrow: what the chunk works in is the caller's memory, slices and tuples too."""
    import numba

    from quadform.borrow import borrowed

    @numba.njit
    def fill(a, pair):
        b, (c, k) = borrowed((a, pair))
        view = b[1:3]
        view[:] = 7.0
        c[0] = k
        return 0

    a, c = np.zeros(4), np.zeros(2)
    fill(a, (c, 5.0))
    assert a.tolist() == [0.0, 7.0, 7.0, 0.0] and c.tolist() == [5.0, 0.0]


def test_ccall_calls_a_c_function_by_address():
    """quadform.ccall: libc's abs(int) and ffsl(long) (first set bit) called from numba by address."""
    import ctypes
    import ctypes.util

    import numba

    from quadform.ccall import ccall

    libc = ctypes.CDLL(ctypes.util.find_library("c"))
    addr = {n: ctypes.cast(getattr(libc, n), ctypes.c_void_p).value for n in ("abs", "ffsl")}

    @numba.njit
    def call(a_abs, a_ffsl, i, n):
        return ccall(a_abs, (i,)), ccall(a_ffsl, (n,))

    assert call(addr["abs"], addr["ffsl"], np.int32(-5), np.int64(1 << 40)) == (5, 41)


def test_load_and_store_by_address():
    """quadform.ccall.load_* / store_*: a numpy buffer read and written by its address."""
    import numba

    from quadform.ccall import load_f64, load_i64, store_f64, store_i64

    @numba.njit
    def swap_and_count(fa, ia):
        a, b = load_f64(fa), load_f64(fa + 8)
        store_f64(fa, b)
        store_f64(fa + 8, a)
        store_i64(ia, load_i64(ia) + 1)
        return a + b

    f, i = np.array([1.5, -2.25]), np.array([41], dtype=np.int64)
    assert swap_and_count(f.ctypes.data, i.ctypes.data) == -0.75
    assert f.tolist() == [-2.25, 1.5] and i.tolist() == [42]


def test_borrowed_passes_other_values_through():
    """Numbers, and reference-counted values that are not arrays (a string), come back as they are."""
    import numba

    from quadform.borrow import borrowed

    @numba.njit
    def f(t):
        n, s, a = borrowed(t)
        return n + a[0], s + "!"

    for _ in range(3):  # a reference miscount would free the string
        assert f((2, "ok", np.ones(1))) == (3.0, "ok!")


def test_argument_types_are_numbas_own():
    """quadform.argtypes.typeof (the loop's argument types without numba's typeof at every call)
    gives numba.typeof's type for every kind it keys, and leaves the others to it: arrays of each
    layout, dtype and write flag, ints at numba's bucket edges, (named) tuples; and for the
    arguments of the shipped scenarios' compiled runs."""
    from collections import namedtuple

    import numba

    from quadform import argtypes
    from quadform.compiled import CompiledRun, _freeze
    from quadform.scenario import load_scenario

    a = np.arange(12.0).reshape(3, 4)
    ro = np.ones(3)
    ro.setflags(write=False)
    NT = namedtuple("NT", "x y")
    values = [1.5, True, False, 0, 2**31 - 1, 2**31, -2**31, -2**31 - 1, 2**63 - 1, 2**63, 2**64 - 1, -2**63,
              a, a.T, a[:, ::2], a[0], ro, np.zeros(3, dtype=np.int64), np.zeros(2, dtype=bool), np.zeros((2, 2), dtype=np.int32),
              (1.0, a), NT(a, 2.0), NT(NT(1, ro), (a.T, True)), (), "text", np.float64(2.0), None]
    for v in values:
        assert argtypes.typeof(v) == numba.typeof(v), v
        assert argtypes.typeof(v) == numba.typeof(v), v  # from the memo
    with pytest.raises(ValueError):
        argtypes.typeof(2**64)  # numba's error for an int it cannot type
    for name in ("paper_iv_a", "paper_iv_b", "hover_pd"):
        run = CompiledRun(load_scenario(name).simulator())
        args = run._args(0, 0)
        assert [argtypes.typeof(x) for x in args] == [numba.typeof(x) for x in args], name
        assert run.call is not run.fn  # later calls go straight to the overload's machine code
        P = tuple(_freeze(s.kernel.params) for s in run.plan.slots)
        assert argtypes.typeof(P) == numba.typeof(P)

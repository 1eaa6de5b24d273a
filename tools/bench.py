"""Speed of quadform's engines (issue 6): every figure as a table, medians over repeats.

    python tools/bench.py [--repeats 5] [--python-repeats 1] [--quick] [--skip-peers] [--skip-fmu]
                          [--skip-mixed] [--skip-sweeps]

1. Section IV-A (leader + 2 followers, proposed controller, 20 s at 1 ms, logged at 100 Hz,
   summary computed): compiled path cold (a fresh process with an empty cache: numba compiles;
   with the kernels by address, the default, and compiled into the loop, ``solver.kernels:
   inline``; with and without the helper process of ``quadform.compilejobs``), IV-B cold and in
   a fresh process after IV-A (its kernels cached), IV-A with a third follower after IV-A (a new
   diagram of known blocks: IV-A's loop, ``quadform.schedule``), both cold with the machine
   code a wheel ships (``quadform.precompile``), IV-B and the third follower with only IV-A's shipped,
   first run of a fresh process with the disk cache warm, warm runs (by address vs inline, interleaved); the
   Python path; with the MCAP log (wall time, its share, the same with the rows on the main
   thread, CPU time).
2. The proposed controller: one evaluation of its kernel inside a compiled loop, and in Python.
3. Scale: N followers (plant + PD controller + saturation + disturbances, batched blocks) of one
   leader for 10 s at 1 ms: microseconds per follower-step.
4. Peers: the same closed loop (quadrotor (1)-(3) under the hover PD controller, the paper's
   disturbances, 1 ms, 10 s) in quadform (compiled and Python), python-control
   (``interconnect`` + ``input_output_response``), bdsim and PathSim, timed in one run.
   Peers are imported lazily ("not installed" otherwise; ``pip install -e '.[bench]'``).
   The C++ anchor: Drake (pydrake) with its own C++ ``QuadrotorPlant`` and
   ``StabilizingLQRController`` (hover at [0, 0, 1] m, from 5.2 m away), fixed-step RK3 at 1 ms
   (Drake has no classic RK4; its RK3 takes 3 derivative evaluations per step, RK4 4), compared
   per step and per derivative evaluation: a different airframe and controller, the same loop
   shape (plant + state feedback, 12 states), all in C++ but the ``AdvanceTo`` call.
5. The FMU plant: Section IV-A with the exported airframe FMU (Model Exchange, compiled path:
   FMI calls by address from the generated loop) against the native plant, warm runs of the two
   interleaved; the FMU's Python path (fmpy) for reference.
6. Mixed diagram: IV-A with one controller as a Python-only block (``tools/bench_mixed.py``),
   split into the compiled run, that block's own Python methods and the rest.
7. Sweeps: a case of three shipped Monte Carlo files (draw + ``run_case``) against the same run
   warm in the process, and cases per second per core (``tools/bench_sweep.py``).

BLAS is held to one thread (``OPENBLAS_NUM_THREADS=1``, set before numpy loads): the figures
are for one core, and a 3x3 product gains nothing from a second thread that spins.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # one core (see the docstring); before numpy loads
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import quadform  # noqa: E402
from quadform import compilejobs  # noqa: E402
from quadform.kernelcache import SHIPPED_ENV  # noqa: E402

IV_A = ROOT / "scenarios" / "paper_iv_a.yaml"
IV_B = ROOT / "scenarios" / "paper_iv_b.yaml"
#: Section IV-A with a third follower: a new diagram of known block types (quadform.schedule)
THREE = ROOT / "tests" / "data" / "three_followers.yaml"
HOVER = ROOT / "scenarios" / "hover_pd.yaml"
SWARM = ROOT / "scenarios" / "swarm_pd.yaml"
FMU = ROOT / "scenarios" / "paper_iv_a_fmu.yaml"

rows: list[tuple[str, str, str]] = []


def row(what: str, value: str, note: str = "") -> None:
    rows.append((what, value, note))
    print(f"  {what:<58} {value:>16}  {note}", flush=True)


def median_time(fn: Callable[[], Any], repeats: int) -> float:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return statistics.median(out)


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import numba

    return (f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}; Python {platform.python_version()}, "
            f"numpy {np.__version__}, numba {numba.__version__}; one core used")


# -- 1. Section IV-A ------------------------------------------------------------------------
_COLD = """
import sys, time
sys.path.insert(0, {root!r})
t0 = time.perf_counter()
import quadform
r = quadform.run({path!r}, {overrides!r})
print(time.perf_counter() - t0, r.meta["engine"])
"""


def fresh_process(path: Path, cache: str | None, overrides: tuple[str, ...] = (), shipped: str = "",
                  helper: bool = True) -> float:
    """Seconds of a new process's ``quadform.run(path)``, import included; ``shipped``: the
    folders of shipped machine code it may use (default none, as from a checkout); ``helper``:
    a cold compile shared with a helper process (``quadform.compilejobs``, the default)."""
    env = {**os.environ, SHIPPED_ENV: shipped, compilejobs.ENV: "1" if helper else "0"}
    if cache is not None:
        env["QUADFORM_CACHE"] = cache
    out = subprocess.run([sys.executable, "-c", _COLD.format(root=str(ROOT), path=str(path), overrides=list(overrides))],
                         env=env, capture_output=True, text=True, check=True).stdout.split()
    assert out[1] == "compiled", out
    return float(out[0])


INLINE = ("solver.kernels=inline",)


def bench_iv_a(repeats: int, py_repeats: int, quick: bool) -> None:
    print("\n## Section IV-A: leader + 2 followers, 20 s at 1 ms, logged every 10 ms, summary")
    with tempfile.TemporaryDirectory() as empty:
        cold = fresh_process(IV_A, empty)
        then_b = fresh_process(IV_B, empty)  # IV-A's kernels are cached: only IV-B's own compile
    with tempfile.TemporaryDirectory() as empty:
        fresh_process(IV_A, empty)
        then_three = fresh_process(THREE, empty)  # IV-A's loop and kernels: nothing to compile
    with tempfile.TemporaryDirectory() as empty:
        cold_alone = fresh_process(IV_A, empty, helper=False)
        then_b_alone = fresh_process(IV_B, empty, helper=False)
    with tempfile.TemporaryDirectory() as empty:
        cold_inline = fresh_process(IV_A, empty, INLINE)
    row("compiled, cold (new process, empty cache: compiles)", f"{cold:.2f} s",
        f"includes import and numba compilation, shared with a helper process (target <= 2 s); "
        f"in one process: {cold_alone:.2f} s; kernels compiled into the loop (solver.kernels: inline): {cold_inline:.2f} s")
    with tempfile.TemporaryDirectory() as empty:
        cold_b = fresh_process(IV_B, empty)
    with tempfile.TemporaryDirectory() as empty:
        cold_b_alone = fresh_process(IV_B, empty, helper=False)
    with tempfile.TemporaryDirectory() as empty:
        cold_b_inline = fresh_process(IV_B, empty, INLINE)
    row("Section IV-B, cold (new process, empty cache)", f"{cold_b:.2f} s",
        f"(target <= 4 s); in one process: {cold_b_alone:.2f} s; inline: {cold_b_inline:.2f} s")
    row("Section IV-B, new process, the kernels cached by IV-A (a new diagram of known block types)", f"{then_b:.2f} s",
        f"compiles the one kernel IV-A lacks (RB-SMC), IV-A's loop serves; in one process: {then_b_alone:.2f} s")
    row("Section IV-A with a third follower, new process after IV-A (a new diagram of known block types)",
        f"{then_three:.2f} s", "IV-A's loop (the calls are rows of its schedule) and kernels: nothing compiled")
    bench_shipped()
    quadform.run(IV_A)  # make sure the default cache is warm
    first = fresh_process(IV_A, None)
    row("compiled, first run of a new process (disk cache warm)", f"{first:.2f} s", "includes `import quadform`")
    sc = quadform.load_scenario(IV_A)
    quadform.run(sc)
    warm = median_time(lambda: quadform.run(sc), repeats)
    row("compiled, warm", f"{warm * 1e3:.0f} ms", f"{20.0 / warm:.0f}x real time (target <= 200 ms)")
    bench_kernel_links(sc, repeats)
    if quick:
        scp = quadform.load_scenario(IV_A, ["time.stop=2", "solver.engine=python"])
        py = 10 * median_time(lambda: quadform.run(scp), py_repeats)
        note = "(2 s run x 10)"
    else:
        scp = quadform.load_scenario(IV_A, ["solver.engine=python"])
        py = median_time(lambda: quadform.run(scp), py_repeats)
        note = ""
    row("Python path", f"{py:.2f} s", f"{note} compiled is {py / warm:.0f}x faster")
    bench_log_share(sc, repeats)


def bench_shipped() -> None:
    """Cold starts with the machine code a wheel ships (``quadform.precompile``, built here
    first, not timed): an empty cache, as a wheel's first run."""
    from quadform.precompile import precompile

    with tempfile.TemporaryDirectory() as both, tempfile.TemporaryDirectory() as only_a:
        t0 = time.perf_counter()
        precompile(both, ["paper_iv_a", "paper_iv_b"])
        build = time.perf_counter() - t0
        precompile(only_a, ["paper_iv_a"])
        with tempfile.TemporaryDirectory() as empty:
            a = fresh_process(IV_A, empty, shipped=both)
        with tempfile.TemporaryDirectory() as empty:
            b = fresh_process(IV_B, empty, shipped=both)
        with tempfile.TemporaryDirectory() as empty:
            b_new = fresh_process(IV_B, empty, shipped=only_a)
        with tempfile.TemporaryDirectory() as empty:
            three_new = fresh_process(THREE, empty, shipped=only_a)
    row("Section IV-A, cold with the wheel's shipped code (new process, empty cache)", f"{a:.2f} s",
        f"target <= 2 s; the generic-CPU code of `quadform.precompile` (IV-A + IV-B built in {build:.0f} s)")
    row("Section IV-B, cold with the wheel's shipped code", f"{b:.2f} s", "target <= 4 s")
    row("Section IV-B, cold, only IV-A's code shipped (a new diagram of known blocks)", f"{b_new:.2f} s",
        "compiles its one kernel IV-A lacks (IV-A's loop serves)")
    row("Section IV-A with a third follower, cold, only IV-A's code shipped", f"{three_new:.2f} s",
        "a wheel user's new formation: IV-A's shipped loop and kernels, nothing compiled")


def bench_kernel_links(sc: Any, repeats: int) -> None:
    """IV-A warm with the kernels called by address (the default) and compiled into the loop
    (``solver.kernels: inline``), interleaved run by run; medians and minima."""
    sc_inline = quadform.load_scenario(IV_A, list(INLINE))
    quadform.run(sc_inline)
    n = max(repeats, 11)
    wall: dict[str, list[float]] = {"by_address": [], "inline": []}
    for _ in range(n):
        for name, s in (("by_address", sc), ("inline", sc_inline)):
            t0 = time.perf_counter()
            quadform.run(s)
            wall[name].append(time.perf_counter() - t0)
    med = {k: statistics.median(v) for k, v in wall.items()}
    low = {k: min(v) for k, v in wall.items()}
    row("  kernels by address / compiled into the loop (inline), warm", f"{med['by_address'] * 1e3:.0f} / {med['inline'] * 1e3:.0f} ms",
        f"ratio {med['by_address'] / med['inline']:.3f} (minima {low['by_address'] / low['inline']:.3f}; target: "
        f"no more than 10 % slower); {n} interleaved repeats")


def bench_log_share(sc: Any, repeats: int) -> None:
    """IV-A with the MCAP log (all ports, 3D scene): wall time with the rows delivered in the
    thread that overlaps the next chunk (the default, ``quadform.handover``) and on the main
    thread, and the CPU time of both threads (what a machine with no free core pays). The three
    runs (no log, log in the thread, log on the main thread) are interleaved, repeat by repeat,
    so that a machine whose speed drifts biases none of them; medians and minima. The share is
    also given paired: the median over the repeats of each repeat's own share (its logged run
    against the unlogged run just before it). This guest's speed flips between two levels
    (~1.4x apart) for seconds at a time; a flip between the groups' medians moves the unpaired
    share by several points, while a pair, 0.4 s apart, mostly sits in one level."""
    from quadform import compiled

    n = max(repeats, 15)
    wall: dict[str, list[float]] = {"none": [], "thread": [], "main": []}
    cpu: dict[str, list[float]] = {"none": [], "thread": []}
    with tempfile.TemporaryDirectory() as d:
        quadform.run(sc, out=Path(d) / "w.mcap")
        for _ in range(n):
            for name, out, overlap in (("none", None, True), ("thread", Path(d) / "a.mcap", True),
                                       ("main", Path(d) / "m.mcap", False)):
                compiled.OVERLAP_SINKS = overlap
                try:
                    c0, t0 = time.process_time(), time.perf_counter()
                    quadform.run(sc, out=out)
                    wall[name].append(time.perf_counter() - t0)
                    if name in cpu:
                        cpu[name].append(time.process_time() - c0)
                finally:
                    compiled.OVERLAP_SINKS = True
    med = {k: statistics.median(v) for k, v in wall.items()}
    low = {k: min(v) for k, v in wall.items()}

    def share(k: str, of: dict[str, float]) -> float:
        return 100 * (of[k] - of["none"]) / of[k]

    def paired(k: str) -> float:
        return statistics.median(100 * (a - b) / a for a, b in zip(wall[k], wall["none"]))

    row("compiled, warm, with the MCAP log", f"{med['thread'] * 1e3:.0f} ms",
        f"all ports, 3D scene; the log's share of the wall time: paired {paired('thread'):.0f} %, medians "
        f"{share('thread', med):.0f} % (minima: {low['thread'] * 1e3:.0f} vs {low['none'] * 1e3:.0f} ms, "
        f"{share('thread', low):.0f} %; target <= 15 %); {n} interleaved repeats")
    row("  the same, rows to the log on the main thread", f"{med['main'] * 1e3:.0f} ms",
        f"share: paired {paired('main'):.0f} %, medians {share('main', med):.0f} % (minima {share('main', low):.0f} %; "
        "no overlap with the next chunk)")
    cp, cl = statistics.median(cpu["none"]), statistics.median(cpu["thread"])
    row("  CPU time (both threads) without / with the log", f"{cp * 1e3:.0f} / {cl * 1e3:.0f} ms",
        f"the log's CPU share {100 * (cl - cp) / cl:.0f} % (what a machine with no free core pays)")


def bench_startup(repeats: int) -> None:
    """A fresh ``quadform run paper_iv_a --quiet`` with a warm cache, and where its time goes
    (tools/bench_startup.py, in its own processes)."""
    print("\n## A fresh process with a warm cache (tools/bench_startup.py)")
    out = subprocess.run([sys.executable, str(ROOT / "tools" / "bench_startup.py"), "--repeats", str(max(repeats, 7)), "--no-image"],
                         capture_output=True, text=True, check=True).stdout
    print(out.rstrip())
    lines = [ln.rsplit(None, 2) for ln in out.splitlines() if ln and not ln.startswith("#")]
    wall = {ln[0].strip(): float(ln[1]) for ln in lines if len(ln) == 3 and ln[1].replace(".", "").isdigit()}
    total = wall.get("quadform run paper_iv_a --quiet")
    loop = wall.get("run: the compiled loop", 0.0)
    if total is not None:
        skip = ("python -c pass", "python -c 'import quadform'", "quadform run paper_iv_a --quiet",
                "sum of the medians", "run: the compiled loop", "all but the compiled loop")
        split = ", ".join(f"{k} {v:.0f}" for k, v in wall.items() if k not in skip and v >= 2 and not k.startswith("no image"))
        no_image = wall.get("no image: quadform run paper_iv_a --quiet")
        row("`quadform run paper_iv_a --quiet`, fresh process, warm cache", f"{total / 1e3:.2f} s",
            f"around the compiled loop ({loop:.0f} ms): {total - loop:.0f} ms (target <= 400 ms); ms: {split}"
            + (f"; without the run image (numba imported, QUADFORM_RUN_IMAGE=0), interleaved: {no_image:.0f} ms" if no_image else ""))


# -- mixed diagrams, sweeps ------------------------------------------------------------------
def _tool(name: str) -> Any:
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def bench_mixed(repeats: int) -> None:
    """IV-A with f1.ctrl as a Python-only block called from the compiled loop (tools/bench_mixed.py)."""
    mx = _tool("bench_mixed")
    print(f"\n## Mixed diagram: Section IV-A with {mx.WHICH} Python-only (its methods called from the compiled loop)")
    py_cls = mx.python_only_controller()
    quadform.run(mx.scenario(0.01, "auto"))  # both diagrams loaded (or compiled) first
    quadform.run(mx.scenario(0.01, "auto", py_cls))
    t_comp, _ = mx.timed(20.0, "auto", None, repeats)
    t_mixed, _ = mx.timed(20.0, "auto", py_cls, max(1, repeats // 2))
    timed_cls, stats = mx.instrumented(py_cls)
    mx.timed(20.0, "auto", timed_cls, 1)
    own = sum(v[1] for v in stats.values())
    calls = int(sum(v[0] for v in stats.values()))
    row("IV-A mixed (f1.ctrl as Python calls)", f"{t_mixed:.2f} s",
        f"= compiled {t_comp:.2f} s + the block's own methods {own:.2f} s ({calls} calls) "
        f"+ the rest {t_mixed - t_comp - own:.2f} s")


SWEEP_FILES = ("montecarlo_safety.yaml", "montecarlo_safety_rbsmc.yaml", "montecarlo_fair_interior.yaml")


def bench_sweeps(cases: int) -> None:
    """A sweep case (draw + run_case) against the same run warm in the process (tools/bench_sweep.py)."""
    sw = _tool("bench_sweep")
    print(f"\n## Sweeps: a case against the same run warm, medians of {cases} cases after a warm-up case")
    for name in SWEEP_FILES:
        ref, case, ratio = sw.bench_file(ROOT / "scenarios" / name, cases)
        row(f"sweep case, {name}", f"{case * 1e3:.0f} ms",
            f"{ratio:.2f}x the run warm ({ref * 1e3:.0f} ms; target <= 1.3x); {1 / case:.1f} cases/s per core")


# -- 2. proposed controller ------------------------------------------------------------------
def bench_proposed(repeats: int) -> None:
    import numba

    from quadform.borrow import borrowed
    from quadform.compiled import _freeze, _register_jitables
    from quadform_blocks import proposed as pm

    print("\n## Proposed controller: one evaluation (outputs and dx/dt)")
    _register_jitables()
    ctrl = pm.ProposedController("c")
    c = _freeze(ctrl._c)
    x = ctrl.x0.copy()
    args = (6.5, 0.9, 1.0, np.array([1.0, 2.0, 3.0]), np.array([0.1, 0.2, 0.3]), 0.1, 0.05, 0.01,
            np.array([1.0, 1.0, 1.0]), np.array([0.1, 0.1, 0.1]), np.array([0.05, 0.04, 0.1]), np.array([0.01, 0.02, 0.0]))
    outs = [np.empty(k) for k in pm.OUTPUT_SIZES]
    dx = np.empty(x.size)
    kern = pm.proposed_kernel

    @numba.njit
    def loop(n, x, l, a, b, vi, ai, psi, dpsi, ddpsi, p, v, q, dq, c, o0, o1, o2, o3, o4, o5, o6, o7, o8, o9, o10, o11, dx):
        # the arrays borrowed as in the engine's generated loop (quadform.borrow)
        x, vi, ai, p, v, q, dq, c, o0, o1, o2, o3, o4, o5, o6, o7, o8, o9, o10, o11, dx = borrowed(
            (x, vi, ai, p, v, q, dq, c, o0, o1, o2, o3, o4, o5, o6, o7, o8, o9, o10, o11, dx))
        s = 0
        for _ in range(n):
            s += kern(0.0, x, l, a, b, vi, ai, psi, dpsi, ddpsi, p, v, q, dq, c, o0, o1, o2, o3, o4, o5, o6, o7, o8, o9, o10, o11, dx)
        return s

    loop(1, x, *args, c, *outs, dx)
    n = 200_000
    t = median_time(lambda: loop(n, x, *args, c, *outs, dx), repeats)
    row("kernel inside compiled code", f"{t / n * 1e6:.2f} µs", "per evaluation per follower (target <= 5 µs)")
    u = tuple(np.asarray(a) for a in args)
    m = 2000

    def py():
        for _ in range(m):
            ctrl._memo_key = None
            ctrl.output(0.0, x, u, ctrl.p)

    t = median_time(py, repeats)
    row("Python method (same kernel in CPython)", f"{t / m * 1e6:.1f} µs", "the Python path's cost")


# -- 3. scale ----------------------------------------------------------------------------------
def bench_scale(ns: list[int], repeats: int) -> None:
    print("\n## Scale: N followers of one leader, 10 s at 1 ms (batched blocks: quadrotor_batch, pd_hover_batch, ...)")
    for n in ns:
        sc = quadform.load_scenario(SWARM, [f"swarm.n={n}"])
        quadform.run(sc)
        r = max(1, repeats if n < 1000 else min(repeats, 3))
        t = median_time(lambda: quadform.run(sc), r)
        row(f"N = {n:<5} compiled, warm", f"{t:.3f} s", f"{t / (n * 10_000) * 1e6:.3f} µs per follower-step")


# -- 4. peers ------------------------------------------------------------------------------------
def closed_loop():
    """The hover_pd loop as plain Python functions (quadform's kernels, run by CPython)."""
    from quadform_blocks.pd import PDPositionController, pd_hover_output
    from quadform_blocks.plant import QuadrotorPlant, plant_derivatives
    from quadform_blocks.saturation import saturate

    plant, ctrl = QuadrotorPlant("plant"), PDPositionController("ctrl")
    Pp, Pc = plant.kernel().params, ctrl.kernel().params
    ref = np.array([1.0, -1.0, 5.0])
    F, tau = np.empty(1), np.empty(3)

    def control(x):
        pd_hover_output(0.0, None, ref, x[0:3], x[3:6], x[6:9], x[9:12], Pc, F, tau)
        return saturate(F[0], 20.0, 100.0), tau.copy()

    def dynamics(t, x, u, tq):
        d = np.array([math.sin(t), math.sin(t), math.cos(t)])
        td = np.array([math.sin(math.pi * t), math.sin(math.pi * t), math.cos(math.pi * t)])
        dx = np.empty(12)
        plant_derivatives(t, x, u, tq, d, td, Pp, dx)
        return dx

    return control, dynamics, np.zeros(12)


def peer_control(T: float):
    import control as ct

    control, dynamics, x0 = closed_loop()
    plant = ct.nlsys(lambda t, x, u, p: dynamics(t, x, u[0], u[1:4]), lambda t, x, u, p: x,
                     inputs=["F", "t1", "t2", "t3"], outputs=[f"x{i}" for i in range(12)], states=12, name="plant")

    def ctl_out(t, x, u, p):
        F, tq = control(u)
        return np.array([F, *tq])

    ctrl = ct.nlsys(None, ctl_out, inputs=[f"x{i}" for i in range(12)], outputs=["F", "t1", "t2", "t3"], name="ctrl")
    sys_ = ct.interconnect([plant, ctrl], inputs=[], outputs=[f"x{i}" for i in range(12)])
    ts = np.linspace(0.0, T, int(round(T / 1e-2)) + 1)

    def run():
        r = ct.input_output_response(sys_, ts, 0, X0=x0, solve_ivp_kwargs={"max_step": 1e-3})
        return r.outputs[:, -1]

    return run, "interconnect + input_output_response, RK45 with max_step 1 ms"


def peer_bdsim(T: float):
    import bdsim

    control, dynamics, x0 = closed_loop()

    def run():
        sim = bdsim.BDSim(animation=False, graphics=False, progress=False, banner=False)
        bd = sim.blockdiagram()
        integ = bd.INTEGRATOR(x0=x0)
        clock = bd.TIME()
        ctl = bd.FUNCTION(lambda x: control(x), nin=1, nout=2)
        plant = bd.FUNCTION(lambda t, x, F, tq: dynamics(t, x, F, tq), nin=4, nout=1)
        bd.connect(integ, ctl[0], plant[1])
        bd.connect(clock, plant[0])
        bd.connect(ctl[0], plant[2])
        bd.connect(ctl[1], plant[3])
        bd.connect(plant, integ)
        bd.compile(report=False, verbose=False)
        with contextlib.redirect_stdout(io.StringIO()):  # bdsim reports on stdout
            out = sim.run(bd, T=T, dt=1e-2, max_step=1e-3, solver="RK45")
        return np.asarray(out.x[-1])

    return run, "INTEGRATOR + FUNCTION blocks, RK45 with max_step 1 ms"


def peer_pathsim(T: float):
    from pathsim import Simulation
    from pathsim.blocks import ODE
    from pathsim.solvers import RK4

    control, dynamics, x0 = closed_loop()

    def rhs(x, u, t):
        F, tq = control(x)
        return dynamics(t, x, F, tq)

    def run():
        ode = ODE(rhs, x0.copy())
        sim = Simulation([ode], [], dt=1e-3, Solver=RK4, log=False)
        sim.run(T, adaptive=False)
        return np.asarray(ode.engine.get())

    return run, "one ODE block (its ports are scalars), fixed-step RK4 1 ms"


def peer_drake(T: float, repeats: int) -> tuple[float, int, int]:
    """(median wall s, steps, derivative evaluations) of Drake's C++ quadrotor + LQR over T s."""
    from pydrake.examples import QuadrotorPlant, StabilizingLQRController
    from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
    from pydrake.systems.framework import DiagramBuilder

    builder = DiagramBuilder()
    plant = builder.AddSystem(QuadrotorPlant())
    ctrl = builder.AddSystem(StabilizingLQRController(plant, [0.0, 0.0, 1.0]))
    builder.Connect(plant.get_output_port(0), ctrl.get_input_port(0))
    builder.Connect(ctrl.get_output_port(0), plant.get_input_port(0))
    diagram = builder.Build()
    out = []
    for _ in range(repeats):
        sim = Simulator(diagram)
        ctx = sim.get_mutable_context()
        x0 = np.zeros(12)
        x0[:3] = [1.0, -1.0, 5.0]
        ctx.SetContinuousState(x0)
        integ = ResetIntegratorFromFlags(sim, "runge_kutta3", 1e-3)
        integ.set_fixed_step_mode(True)
        sim.Initialize()
        t0 = time.perf_counter()
        sim.AdvanceTo(T)
        out.append(time.perf_counter() - t0)
        x = ctx.get_continuous_state_vector().CopyToVector()
        if np.abs(x[:3] - [0.0, 0.0, 1.0]).max() > 1e-3:
            raise RuntimeError(f"Drake's LQR did not reach hover: p(T) = {x[:3]}")
    return statistics.median(out), integ.get_num_steps_taken(), integ.get_num_derivative_evaluations()


def bench_peers(repeats: int) -> None:
    T = 10.0
    print("\n## Peers: quadrotor (1)-(3) + hover PD + disturbances, 1 ms, 10 s")
    sc = quadform.load_scenario(HOVER)
    ref = quadform.run(sc)
    x_ref = np.concatenate([ref[f"plant.{k}"][-1] for k in ("p", "v", "q", "dq")])
    base = median_time(lambda: quadform.run(sc), repeats)
    row("quadform, compiled", f"{base * 1e3:.1f} ms", "1.0 (6 blocks, fixed-step RK4, logging 100 Hz)")
    scp = quadform.load_scenario(HOVER, ["solver.engine=python"])
    t = median_time(lambda: quadform.run(scp), max(1, repeats // 2))
    row("quadform, Python path", f"{t:.2f} s", f"{t / base:.0f}x quadform compiled")
    for name, make in (("python-control", peer_control), ("bdsim", peer_bdsim), ("PathSim", peer_pathsim)):
        try:
            run, how = make(T)
        except ImportError:
            row(name, "not installed", "")
            continue
        try:
            t0 = time.perf_counter()
            x_end = run()
            t = time.perf_counter() - t0
        except Exception as e:  # a peer's API changed: report, do not stop the benchmark
            row(name, "failed", f"{type(e).__name__}: {e}"[:80])
            continue
        dx = float(np.abs(np.asarray(x_end, dtype=float).ravel()[:12] - x_ref).max())
        row(name, f"{t:.2f} s", f"{t / base:.0f}x quadform compiled; {how}; max |x(10 s) - quadform's| = {dx:.1e}")
    try:
        t, steps, evals = peer_drake(T, repeats)
    except ImportError:
        row("Drake (C++ QuadrotorPlant + StabilizingLQRController)", "not installed", "pip install drake")
        return
    n = int(round(T / 1e-3))
    row("Drake (C++ QuadrotorPlant + StabilizingLQRController)", f"{t * 1e3:.1f} ms",
        f"{t / base:.2f}x quadform compiled; RK3 fixed 1 ms: {steps} steps, {evals} derivative evaluations; "
        f"per step {t / steps * 1e6:.2f} us vs quadform {base / n * 1e6:.2f} us (RK4, 4 evaluations + 100 Hz log); "
        f"per evaluation {t / evals * 1e6:.2f} vs {base / (4 * n) * 1e6:.2f} us")


# -- 5. FMU --------------------------------------------------------------------------------------
def bench_fmu(repeats: int, py_repeats: int) -> None:
    print("\n## FMU plant: Section IV-A with the exported airframe FMU (Model Exchange) as both followers' plants")
    try:
        from quadform.fmu.build import build_fmus

        build_fmus(models=["quadrotor"])
    except Exception as e:
        row("FMU", "not built", f"{type(e).__name__}: {e}"[:80])
        return
    scs = {"native": quadform.load_scenario(IV_A), "fmu": quadform.load_scenario(FMU)}
    engine = {k: quadform.run(sc).meta["engine"] for k, sc in scs.items()}
    times: dict[str, list[float]] = {k: [] for k in scs}
    for _ in range(max(repeats, 5)):  # interleaved, so that both see the same machine state
        for k, sc in scs.items():
            t0 = time.perf_counter()
            quadform.run(sc)
            times[k].append(time.perf_counter() - t0)
    t_nat, t_fmu = (statistics.median(times[k]) for k in ("native", "fmu"))
    row(f"FMU plants, 20 s (engine: {engine['fmu']}), warm", f"{t_fmu * 1e3:.0f} ms",
        f"{t_fmu / t_nat:.2f}x the native plants (target <= 1.5x)")
    row(f"native plants, 20 s (engine: {engine['native']}), warm", f"{t_nat * 1e3:.0f} ms", "interleaved with the FMU runs")
    scp = quadform.load_scenario(FMU, ["time.stop=2", "solver.engine=python"])
    t_py = 10 * median_time(lambda: quadform.run(scp), py_repeats)
    row("FMU plants, Python path (fmpy)", f"{t_py:.1f} s", f"(2 s run x 10) compiled is {t_py / t_fmu:.0f}x faster")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--python-repeats", type=int, default=1, help="repeats of the slow Python-path runs")
    ap.add_argument("--quick", action="store_true", help="Python path of IV-A on 2 s (x10), N up to 100")
    ap.add_argument("--skip-peers", action="store_true")
    ap.add_argument("--skip-fmu", action="store_true")
    ap.add_argument("--skip-mixed", action="store_true", help="skip the mixed diagram (about 10 s a run)")
    ap.add_argument("--skip-sweeps", action="store_true")
    args = ap.parse_args()
    print(f"# quadform benchmark - {machine()}")
    print(f"# medians over {args.repeats} repeats (Python-path runs: {args.python_repeats}); cache: {quadform.compiled.cache_dir()}")
    bench_iv_a(args.repeats, args.python_repeats, args.quick)
    bench_startup(args.repeats)
    bench_proposed(args.repeats)
    bench_scale([1, 10, 100] if args.quick else [1, 10, 100, 1000], args.repeats)
    if not args.skip_peers:
        bench_peers(args.repeats)
    if not args.skip_fmu:
        bench_fmu(args.repeats, args.python_repeats)
    if not args.skip_mixed:
        bench_mixed(args.repeats)
    if not args.skip_sweeps:
        bench_sweeps(args.repeats)
    print("\n| figure | value | note |\n|---|---:|---|")
    for what, value, note in rows:
        print(f"| {what} | {value} | {note} |")


if __name__ == "__main__":
    import quadform.compiled  # noqa: F401

    main()

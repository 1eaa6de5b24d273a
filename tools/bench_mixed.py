"""Mixed diagrams (issue 14): Section IV-A with one controller as a Python-only block.

    python tools/bench_mixed.py [--repeats 3] [--stop 20] [--skip-python]

Runs Section IV-A (20 s at 1 ms) four ways, warm (compiled code loaded from the disk cache, one
run first), medians over the repeats:

1. compiled: every block has a kernel;
2. mixed: follower 1's controller without a kernel (a subclass whose ``kernel()`` is None),
   called from the compiled loop as Python calls (``quadform.compiled.PyCalls``);
3. the Python path (``solver.engine: python``, one run: it takes ~20 s);
4. that block's own Python cost: one mixed run with its methods timed (calls x time per call),
   and one with the whole Python side of the callbacks timed (``PyCalls._call``: the methods plus
   the writing of their outputs into the signal buffer, as the Python path writes them).

The split printed: mixed = compiled + the block's own methods + the glue (outputs written into
the buffers, the callback's dispatch) + the rest (C to Python transitions, the GIL; the
machine's noise). No assertions: a measurement only.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections import defaultdict
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # one core, as tools/bench.py
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import quadform  # noqa: E402

WHICH = "f1.ctrl"


def python_only_controller():
    """ProposedController without a kernel (its Python methods unchanged)."""
    from quadform_blocks.proposed import ProposedController

    class PythonOnlyProposed(ProposedController):
        def kernel(self):
            return None

    return PythonOnlyProposed


def scenario(stop: float, engine: str, cls=None):
    sc = quadform.load_scenario("paper_iv_a", [f"time.stop={stop}", f"solver.engine={engine}"])
    if cls is not None:
        dict(sc.built.blocks)[WHICH].__class__ = cls
    return sc


def timed(stop: float, engine: str, cls, repeats: int) -> tuple[float, quadform.Result]:
    times, res = [], None
    for _ in range(repeats):
        sc = scenario(stop, engine, cls)
        t0 = time.perf_counter()
        res = quadform.run(sc)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), res  # type: ignore[return-value]


def instrumented(base: type) -> tuple[type, dict[str, list[float]]]:
    """A subclass of ``base`` whose Python methods record (calls, seconds)."""
    stats: dict[str, list[float]] = defaultdict(lambda: [0, 0.0])
    ns = {}
    for name in ("output", "derivatives", "indicators", "handle_event", "initialize"):
        method = getattr(base, name)

        def wrap(self, *a, _m=method, _n=name):
            t0 = time.perf_counter()
            try:
                return _m(self, *a)
            finally:
                s = stats[_n]
                s[0] += 1
                s[1] += time.perf_counter() - t0

        ns[name] = wrap
    return type("Timed" + base.__name__, (base,), ns), stats


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--stop", type=float, default=20.0)
    ap.add_argument("--skip-python", action="store_true", help="skip the Python path (about 20 s)")
    args = ap.parse_args()
    stop = args.stop
    py_cls = python_only_controller()
    quadform.run(scenario(0.01, "auto"))  # load (or compile) both diagrams first
    warm = quadform.run(scenario(0.01, "auto", py_cls))
    print(f"# Section IV-A, {stop:g} s at 1 ms; {WHICH} Python-only in the mixed runs; load average "
          f"{os.getloadavg()[0]:.2f}; medians of {args.repeats}")
    print(f"  mixed run's engine: {warm.meta['engine']}, Python blocks: {warm.meta.get('engine_python_blocks')}")
    t_comp, rc = timed(stop, "auto", None, args.repeats)
    t_mixed, rm = timed(stop, "auto", py_cls, args.repeats)
    timed_cls, stats = instrumented(py_cls)
    t_instr, ri = timed(stop, "auto", timed_cls, 1)
    from quadform import compiled

    inside = [0.0]
    call = compiled.PyCalls._call

    def timed_call(self, index, what, t):
        t0 = time.perf_counter()
        try:
            return call(self, index, what, t)
        finally:
            inside[0] += time.perf_counter() - t0

    compiled.PyCalls._call = timed_call
    try:
        t_cb, _ = timed(stop, "auto", py_cls, 1)
    finally:
        compiled.PyCalls._call = call
    same = rm.data.shape == rc.data.shape
    rows = [("IV-A compiled (every block a kernel)", t_comp), ("IV-A mixed (f1.ctrl as Python calls)", t_mixed)]
    if not args.skip_python:
        t_py, rp = timed(stop, "python", py_cls, 1)
        rows.append(("IV-A Python path", t_py))
        same = bool((rm.data == rp.data).all()) and rm.data.shape == rp.data.shape
    own = sum(s[1] for s in stats.values())
    calls = sum(s[0] for s in stats.values())
    for what, t in rows:
        print(f"  {what:<48} {t:8.3f} s")
    print(f"  {WHICH}'s own Python methods (one timed mixed run: {t_instr:.3f} s)")
    for name, (n, sec) in sorted(stats.items()):
        print(f"    {name:<14} {int(n):>8} calls x {sec / max(n, 1) * 1e6:8.1f} us = {sec:7.3f} s")
    glue = inside[0] - own
    rest = t_mixed - t_comp - inside[0]
    print(f"  Python side of the callbacks (one timed mixed run: {t_cb:.3f} s): {inside[0]:.3f} s")
    print(f"  split of the mixed run ({t_mixed:.3f} s): compiled {t_comp:.3f} s + the block's own methods {own:.3f} s "
          f"+ glue {glue:.3f} s ({glue / max(calls, 1) * 1e6:.2f} us per call, {int(calls)} calls) + rest {rest:.3f} s")
    if not args.skip_python:
        print(f"  mixed == Python path, bit for bit: {same}")


if __name__ == "__main__":
    main()

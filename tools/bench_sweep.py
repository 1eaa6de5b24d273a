"""What a case of a sweep costs against the same run warm in process (issue 14), per shipped file.

For each Monte Carlo file of ``scenarios/`` (``montecarlo_*.yaml``; or ``--files``), in one
process, after one warm-up case (the compile of a new diagram structure is the cold start's
business, not the sweep's):

* ``run warm``: ``quadform.run`` of an already loaded case, the in-process reference;
* ``case``: drawing the case (``case_at``: its seed, its draws, its constraints) plus
  ``run_case`` (load with the case's overrides, run, summary and table rows), which is what a
  sweep worker does per case -- with ``solo: true`` a case is one run per follower, and the
  reference is then the same solo runs loaded once;
* the ratio case / run warm (target <= 1.3), and cases per second per core (1 / case).

    python tools/bench_sweep.py [--cases 6] [--files scenarios/montecarlo_safety.yaml ...]

Medians over ``--cases`` cases (cases 1..n of the file). Timings on a loaded machine swing;
the ratio is taken case by case, so both sides see the same load.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import quadform  # noqa: E402
from quadform.sweep import load_sweep  # noqa: E402
from quadform.sweep.draws import case_at  # noqa: E402
from quadform.sweep.worker import run_case  # noqa: E402


def _reference(sw, case) -> float:
    """Wall time of the case's run(s), loaded beforehand (solo: one loaded scenario per follower)."""
    from quadform.scenario import load_scenario, parse_override
    from quadform.sweep.solo import solo_layers

    if not sw.solo:
        sc = load_scenario(sw.scenario, case.overrides)
        t0 = time.perf_counter()
        try:
            quadform.run(sc)
        except quadform.errors.SimulationError:  # an unsafe case stops where it leaves the range
            pass
        return time.perf_counter() - t0
    full = load_scenario(sw.scenario, case.overrides)
    scs = [load_scenario(sw.scenario, layer) for _, layer in
           solo_layers(full.sections.get("formation") or [], [parse_override(o) for o in case.overrides])]
    t0 = time.perf_counter()
    for sc in scs:
        try:
            quadform.run(sc)
        except quadform.errors.SimulationError:
            pass
    return time.perf_counter() - t0


def bench_file(path: Path, n: int) -> tuple[float, float, float]:
    sw = load_sweep(path)
    first = case_at(sw, 0)
    run_case(sw.scenario, first.overrides, 0, first.seed, solo=sw.solo)  # warm-up: compile, caches
    _reference(sw, first)
    ratios, cases, refs = [], [], []
    for k in range(1, n + 1):
        t0 = time.perf_counter()
        c = case_at(sw, k)
        run_case(sw.scenario, c.overrides, k, c.seed, solo=sw.solo)
        t_case = time.perf_counter() - t0
        t_ref = _reference(sw, c)
        ratios.append(t_case / t_ref)
        cases.append(t_case)
        refs.append(t_ref)
    return statistics.median(refs), statistics.median(cases), statistics.median(ratios)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", type=int, default=6)
    ap.add_argument("--files", nargs="*", type=Path)
    args = ap.parse_args()
    files = args.files or sorted((ROOT / "scenarios").glob("montecarlo_*.yaml"))
    load = os.getloadavg()[0]
    print(f"# sweep case cost, medians of {args.cases} cases per file, one process; load average {load:.2f}")
    print("| file | run warm | case (draw + run_case) | case / run | cases per s per core |\n|---|---:|---:|---:|---:|")
    for f in files:
        ref, case, ratio = bench_file(f, args.cases)
        print(f"| {f.name} | {ref * 1e3:.0f} ms | {case * 1e3:.0f} ms | {ratio:.2f} | {1 / case:.2f} |", flush=True)


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""What events cost (quadform.events), on the compiled path, warm.

1. Checking when no event fires: Section IV-A (the zero-crossing functions l - r_a and r_c - l
   of both sensors and both controllers are checked at every step) against the same diagram
   with those functions removed (``indicator_names`` emptied: no event blocks, the blocks' own
   range checks only -- the engine as it was before events).
2. One located event: a bouncing ball (native block, and the bouncingball ME FMU) dropped from
   1 m -- 4 and 11 bounces -- against the same ball dropped from 1000 m (the indicators are
   checked, none crosses); (difference) / (number of events).

Each figure is the minimum over ``--repeats`` runs (interleaved) after a warm-up run; wall time
of ``Simulator.run``. Usage: ``python tools/bench_events.py [--repeats R]``.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Callable

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the checkout: tests.*


def best(fns: dict[str, Callable[[], object]], repeats: int) -> dict[str, tuple[float, object]]:
    for fn in fns.values():
        fn()  # warm-up: compile or load the cache, build the FMUs
    out: dict[str, tuple[float, object]] = {k: (float("inf"), None) for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            res = fn()
            dt = time.perf_counter() - t0
            if dt < out[k][0]:
                out[k] = (dt, res)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()

    from quadform import Diagram, Simulator, SolverOptions
    from quadform.fmu.block import FmuBlock
    from quadform.fmu.build import build_fmus
    from quadform.scenario import load_scenario
    from tests.engine.test_events import Ball

    on = load_scenario("paper_iv_a")
    off = load_scenario("paper_iv_a")
    for _, b in off.built.blocks:
        b.indicator_names = []  # no zero-crossing functions: no event checking at all
    ball_fmu = {p.stem: p for p in build_fmus(models=["bouncingball"], fmi="2")}["bouncingball_fmi2"]

    def native_ball(h0: float) -> Callable[[], object]:
        d = Diagram("ball")
        d.add(Ball("ball", h0=h0))
        built = d.build()
        return lambda: Simulator(built, SolverOptions(t_stop=2.0, dt=1e-3, engine="compiled")).run()

    def fmu_ball(h0: float) -> Callable[[], object]:
        d = Diagram("ball")
        d.add(FmuBlock("ball", path=str(ball_fmu), kind="me", parameters={"h": h0}))
        built = d.build()
        return lambda: Simulator(built, SolverOptions(t_stop=3.0, dt=1e-3, engine="compiled")).run()

    runs = {
        "IV-A, crossings located (default)": lambda: on.simulator().run(),
        "IV-A, no zero-crossing functions": lambda: off.simulator().run(),
        "native ball, 4 bounces": native_ball(1.0),
        "native ball, no bounce": native_ball(1000.0),
        "FMU ball, 11 bounces": fmu_ball(1.0),
        "FMU ball, no bounce": fmu_ball(1000.0),
    }
    t = best(runs, args.repeats)
    for k, (s, res) in t.items():
        print(f"{k:38s} {s * 1e3:9.2f} ms  engine {res.meta['engine']}, events {len(res.events)}")
    a, b = t["IV-A, crossings located (default)"][0], t["IV-A, no zero-crossing functions"][0]
    print(f"\nevent checking when none fires (IV-A): {100 * (a - b) / b:+.1f} % of the run")
    for name, n in (("native ball", 4), ("FMU ball", 11)):
        with_ev = t[f"{name}, {n} bounces"][0]
        without = t[f"{name}, no bounce"][0]
        print(f"one located event ({name}): {(with_ev - without) / n * 1e6:.0f} µs")


if __name__ == "__main__":
    main()

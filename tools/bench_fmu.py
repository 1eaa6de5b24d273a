#!/usr/bin/env python3
"""Per-step cost of the FMU block against the native plant, in the same small closed loop.

The loop is ``tests.support.fmu.closed_loop``: a hover PD controller around one airframe,
either QuadrotorPlant + ThrustSaturation (native, (1)-(3) in numpy) or the quadrotor FMU hosted
by FmuBlock (Model Exchange: the engine's RK4 integrates the FMU's states, 4 evaluations per step;
Co-Simulation: one doStep per step, RK4 inside the FMU). Reported: wall time of
``Simulator.run`` divided by the number of steps, median (and minimum) over repeats, and the
difference to the native loop. Usage: ``python tools/bench_fmu.py [--steps N] [--repeats R]``.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from quadform import Simulator, SolverOptions
from quadform.fmu.build import build_fmus

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the checkout: tests.support
from tests.support.fmu import closed_loop  # noqa: E402


def time_runs(configs: list[tuple[str, object]], steps: int, dt: float, repeats: int) -> dict[str, tuple[list[float], object]]:
    """µs per step of each configuration; repeats are interleaved (round robin) so that a
    change of machine load during the benchmark affects every configuration alike."""
    opts = SolverOptions(t_stop=steps * dt, dt=dt)
    built = {name: d.build() for name, d in configs}
    for b in built.values():
        Simulator(b, opts).run()  # warm-up (imports, first instantiation)
    out: dict[str, tuple[list[float], object]] = {name: ([], None) for name in built}
    for _ in range(repeats):
        for name, b in built.items():
            sim = Simulator(b, opts)
            t0 = time.perf_counter()
            res = sim.run()
            out[name][0].append((time.perf_counter() - t0) / steps * 1e6)
            out[name] = (out[name][0], res)
    return out


def time_blocks(fmus: dict, steps: int, repeats: int) -> list[tuple[str, float]]:
    """The airframe blocks alone, called as the engine calls them in one RK4 step: four stages of
    output + derivatives (native, ME) or one output + do_step (CS); µs per step, median."""
    from quadform.fmu.block import FmuBlock, FmuCoSimBlock
    from quadform_blocks.plant import QuadrotorPlant
    from quadform_blocks.saturation import ThrustSaturation
    from tests.support.fmu import QUADROTOR_PORT_MAP

    rng = np.random.default_rng(0)
    xs = rng.normal(scale=0.1, size=(steps, 4, 12))
    us = [(np.array(50.0 + k % 7), rng.normal(scale=0.01, size=3), np.zeros(3), np.zeros(3)) for k in range(steps)]

    benches: list[tuple[str, object, object]] = []  # (name, step function, cleanup)
    sat, plant = ThrustSaturation("sat"), QuadrotorPlant("plant")

    def native(k: int) -> None:
        F, tau, d, td = us[k]
        for i in range(4):
            u = (np.array(sat.output(0.0, None, (F,), sat.p)[0]), tau, d, td)
            plant.output(k * 1e-3, xs[k, i], u, plant.p)
            plant.derivatives(k * 1e-3, xs[k, i], u, plant.p)

    benches.append(("native plant + saturation", native, None))
    for fmi in (2, 3):
        me = FmuBlock("me", path=str(fmus[f"quadrotor_fmi{fmi}"]), kind="me", port_map=QUADROTOR_PORT_MAP)
        me.start(0.0)

        def me_step(k: int, b=me) -> None:
            for i in range(4):
                t = k * 1e-3 + (0.0, 5e-4, 5e-4, 1e-3)[i]
                b.output(t, xs[k, i], us[k], b.p)
                b.derivatives(t, xs[k, i], us[k], b.p)

        benches.append((f"FMU FMI {fmi} ME", me_step, me))
        cs = FmuBlock("cs", path=str(fmus[f"quadrotor_fmi{fmi}"]), kind="cs", port_map=QUADROTOR_PORT_MAP)

        def cs_step(k: int, b=cs) -> None:
            t = k * 1e-3
            b.output(t, None, us[k], b.p)
            b.do_step(t, 1e-3, us[k])

        benches.append((f"FMU FMI {fmi} CS", cs_step, cs))
    samples: dict[str, list[float]] = {name: [] for name, _, _ in benches}
    for _ in range(repeats):
        for name, step, block in benches:
            if isinstance(block, FmuCoSimBlock):  # a fresh instance: doStep starts at the FMU's time
                block.stop()
                block.start(0.0)
            t0 = time.perf_counter()
            for k in range(steps):
                step(k)
            samples[name].append((time.perf_counter() - t0) / steps * 1e6)
    for _, _, block in benches:
        if block is not None:
            block.stop()
    out = [(name, statistics.median(v)) for name, v in samples.items()]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=2000, help="RK4 steps per run (dt = 1 ms)")
    ap.add_argument("--repeats", type=int, default=7, help="runs per configuration")
    args = ap.parse_args(argv)
    dt = 1e-3
    fmus = {p.stem: p for p in build_fmus(models=["quadrotor"])}
    configs = [("native plant + saturation", closed_loop("native"))]
    for fmi in (2, 3):
        for kind in ("me", "cs"):
            configs.append((f"FMU FMI {fmi} {kind.upper()}", closed_loop("fmu", fmus[f"quadrotor_fmi{fmi}"], kind)))
    timed = time_runs(configs, args.steps, dt, args.repeats)
    ref = timed[configs[0][0]][1]
    rows = []
    for name, (samples, res) in timed.items():
        dev = float(np.max(np.abs(res["plant.p"] - ref["plant.p"])))
        rows.append((name, statistics.median(samples), min(samples), dev))
    base = rows[0][1]
    print(f"closed loop (hover PD + airframe), {args.steps} steps of {dt * 1e3:g} ms, {args.repeats} repeats")
    print(f"{'configuration':<28} {'median µs/step':>15} {'min µs/step':>12} {'overhead µs':>12} {'max |Δp| m':>11}")
    for name, med, mn, dev in rows:
        over = "" if name.startswith("native") else f"{med - base:+.1f}"
        print(f"{name:<28} {med:>15.1f} {mn:>12.1f} {over:>12} {dev:>11.2g}")
    print()
    print("the airframe block alone, called as in one RK4 step (ME/native: 4 x output + derivatives; CS: output + do_step)")
    print(f"{'configuration':<28} {'median µs/step':>15} {'vs native µs':>13}")
    blocks = time_blocks(fmus, args.steps, args.repeats)
    for name, med in blocks:
        over = "" if name.startswith("native") else f"{med - blocks[0][1]:+.1f}"
        print(f"{name:<28} {med:>15.1f} {over:>13}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

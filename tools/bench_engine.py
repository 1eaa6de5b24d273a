"""Engine overhead: microseconds per RK4 step and per block evaluation (pure-Python path).

    python tools/bench_engine.py [--repeats 5]

Two diagrams: a chain of trivial gain blocks on one integrator (dispatch overhead alone), and
the hover_pd scenario (plant + PD + saturation + disturbances). Medians over repeats.
"""
from __future__ import annotations

import argparse
import platform
import statistics
import time
from pathlib import Path

import quadform
from quadform import Diagram, Simulator, SolverOptions
from quadform.stdblocks import Gain, StateSpace

ROOT = Path(__file__).resolve().parents[1]


def chain(n_gains: int) -> Diagram:
    d = Diagram("chain")
    d.add(StateSpace("sys", A=[[0.0]], B=[[1.0]], C=[[1.0]], x0=[1.0]))
    prev = "sys.y"
    for i in range(n_gains):
        d.add(Gain(f"g{i}", k=[[0.999 if i else -1.0]], size=1))
        d.connect(prev, f"g{i}.u")
        prev = f"g{i}.y"
    d.connect(prev, "sys.u")
    return d


def time_run(make_sim, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        sim = make_sim()
        t0 = time.perf_counter()
        sim.run()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    steps = 2000
    print(f"# quadform engine overhead — {platform.processor() or platform.machine()}, Python {platform.python_version()}")
    print(f"{'diagram':<28} {'blocks':>6} {'µs/RK4 step':>12} {'µs/block eval':>14}")
    for n in (1, 10, 50):
        built = chain(n).build()
        t = time_run(lambda: Simulator(built, SolverOptions(t_stop=steps * 1e-3, dt=1e-3, check_finite=True)), args.repeats)
        nb = n + 1
        print(f"{'gain chain':<28} {nb:>6} {t / steps * 1e6:>12.1f} {t / steps / (4 * nb) * 1e6:>14.2f}")
    sc = quadform.load_scenario(ROOT / "scenarios" / "hover_pd.yaml", ["time.stop=2"])
    t = time_run(lambda: sc.simulator(), args.repeats)
    nb = len(sc.built.blocks)
    print(f"{'hover_pd (plant+PD+sat+d)':<28} {nb:>6} {t / 2000 * 1e6:>12.1f} {t / 2000 / (4 * nb) * 1e6:>14.2f}")


if __name__ == "__main__":
    main()

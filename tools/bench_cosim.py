#!/usr/bin/env python3
"""Section IV-A with the followers' airframes as Co-Simulation FMUs in the compiled path, against
the native plants and the Model Exchange FMUs (all compiled).

    python tools/bench_cosim.py [--repeats 3] [--fmi 2|3] [--stop 20] [--python]

Each configuration is the shipped scenario (``scenarios/paper_iv_a.yaml``, 20 s at 1 ms, logged
at 100 Hz, summary computed) or its FMU layer (``scenarios/paper_iv_a_fmu.yaml`` with
``kind: me`` / ``kind: cs``). Warm: one run of each first (numba's cache loaded, FMUs built),
then ``--repeats`` rounds, the configurations interleaved in each round (a change of machine
load hits all alike); the best of the rounds is reported, with the ratio to the native run.
``--python``: also the CS configuration in the Python path, once (slow: tens of seconds).
BLAS is held to one thread, as in ``tools/bench.py``.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy loads

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import quadform  # noqa: E402
from quadform.fmu.build import build_fmus  # noqa: E402
from quadform.scenario import run as run_scenario  # noqa: E402

IV_A = ROOT / "scenarios" / "paper_iv_a.yaml"
IV_A_FMU = ROOT / "scenarios" / "paper_iv_a_fmu.yaml"


def configurations(fmu: Path, stop: float) -> dict[str, tuple[Path, list[str]]]:
    common = [f"time.stop={stop}", "solver.engine=compiled"]
    return {
        "native plants": (IV_A, common),
        "ME FMUs (compiled)": (IV_A_FMU, [f"f*.plant.path={fmu}", "f*.plant.kind=me", *common]),
        "CS FMUs (compiled)": (IV_A_FMU, [f"f*.plant.path={fmu}", "f*.plant.kind=cs", *common]),
    }


def timed(path: Path, overrides: list[str]) -> tuple[float, dict]:
    sc = quadform.load_scenario(path, overrides)
    t0 = time.perf_counter()
    res = run_scenario(sc)
    return time.perf_counter() - t0, res.meta


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3, help="timed rounds (default 3; the best is reported)")
    ap.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version of the airframe FMU (default 2)")
    ap.add_argument("--stop", type=float, default=20.0, help="simulated time [s] (default 20, the paper's)")
    ap.add_argument("--python", action="store_true", help="also time the CS FMUs in the Python path (once)")
    args = ap.parse_args(argv)
    fmu = next(p for p in build_fmus(models=["quadrotor"]) if p.stem == f"quadrotor_fmi{args.fmi}")
    confs = configurations(fmu, args.stop)
    for name, (path, ov) in confs.items():  # warm-up: numba's cache, FMU extraction, imports
        _, meta = timed(path, ov)
        assert meta["engine"] == "compiled", (name, meta.get("engine_reason"))
    best = {name: float("inf") for name in confs}
    for _ in range(args.repeats):
        for name, (path, ov) in confs.items():
            best[name] = min(best[name], timed(path, ov)[0])
    native = best["native plants"]
    print(f"Section IV-A, {args.stop:g} s at 1 ms, quadrotor FMU FMI {args.fmi}; warm, best of {args.repeats}")
    for name, t in best.items():
        print(f"  {name:<28} {t:8.3f} s   {t / native:5.2f}x native")
    if args.python:
        path, ov = confs["CS FMUs (compiled)"]
        t, meta = timed(path, [*ov[:-1], "solver.engine=python"])
        print(f"  {'CS FMUs (Python path)':<28} {t:8.3f} s   {t / native:5.2f}x native")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

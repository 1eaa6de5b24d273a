#!/usr/bin/env python3
"""The proposed controller exported as a native FMU (``quadform fmu export``) against the same
kernel in the compiled loop.

    python tools/bench_fmu_export.py [--repeats 3] [--stop 20] [--steps 20000]

1. Section IV-A (20 s at 1 ms, compiled, warm): native, and with f1.ctrl replaced by its exported
   FMU (FMI 2, Model Exchange and Co-Simulation) -- the extra time per step is what the FMU costs
   over the kernel called inside the generated loop (one controller of two; ME: 4 evaluations per
   RK4 step through fmi2SetTime / fmi2SetReal / fmi2SetContinuousStates / fmi2GetDerivatives /
   fmi2GetReal; CS: one fmi2DoStep with its own RK4, i.e. 4 kernel calls inside the FMU).
2. The controller alone, RK4 at 1 ms with its start inputs, ``--steps`` steps: the kernel in a
   numba loop (4 evaluations per step) against the FMU driven by the C test host
   (``fmus/testhost/fmi2_host.c``, no Python at all), ME and CS.

Warm: one run of each first (numba's cache, the FMU built), then ``--repeats`` interleaved rounds;
the best is reported. BLAS on one thread, as in ``tools/bench.py``.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy loads

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import numpy as np  # noqa: E402

from quadform.fmu.build import FMUS_DIR, find_compiler, fmi_headers  # noqa: E402
from quadform.fmu.export import _initial_point, export_block, port_map  # noqa: E402
from quadform.scenario import load_scenario  # noqa: E402
from quadform.scenario import run as run_scenario  # noqa: E402

KEYS = ("l_d", "alpha_d", "beta_d", "r_a", "r_c")


def layer(tmp: Path) -> Path:
    """paper_iv_a with the follower's shared parameters no longer routed into ctrl (see the tests)."""
    base = ROOT / "scenarios" / "paper_iv_a.yaml"
    text = (f"extends: {base}\nsubsystems:\n  follower:\n    params:\n"
            + "".join(f"      {k}: {{$delete: [ctrl.{k}]}}\n" for k in KEYS)
            + "blocks:\n  f1: {params: {ctrl.psi_d: {$delete: true}}}\n"
            + "  f2: {params: {ctrl.l_d: 6, ctrl.alpha_d: -pi/3, ctrl.beta_d: -pi/3, ctrl.r_a: 2, ctrl.r_c: 15}}\n")
    (tmp / "layer.yaml").write_text(text)
    return tmp / "layer.yaml"


def timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def numba_loop(block, x0, u0, steps: int) -> float:
    """Seconds for ``steps`` RK4 steps of the kernel in one numba function (4 evaluations a step)."""
    import numba

    from quadform.compiled import _register_jitables
    from quadform.kernel import py_inputs

    _register_jitables()
    k = block.kernel()
    kern = numba.njit(k.output, error_model="numpy")
    args = tuple(py_inputs(block, tuple(u0)))
    sizes = tuple(q.size for q in block.outputs)
    (l, al, be, vl, ac, ps, dps, ddps, p, v, q, dq) = args

    @numba.njit(error_model="numpy")
    def loop(x, n, h, P, ys):
        F, tau, e1, s1, s2, s3, zeta, eta1, eta2, ga, gb, k1 = ys
        k_1, k_2, k_3, k_4 = np.empty(x.size), np.empty(x.size), np.empty(x.size), np.empty(x.size)
        xs = np.empty(x.size)
        for i in range(n):
            t = i * h
            kern(t, x, l, al, be, vl, ac, ps, dps, ddps, p, v, q, dq, P, F, tau, e1, s1, s2, s3, zeta, eta1, eta2, ga, gb, k1, k_1)
            xs[:] = x + 0.5 * h * k_1
            kern(t + 0.5 * h, xs, l, al, be, vl, ac, ps, dps, ddps, p, v, q, dq, P, F, tau, e1, s1, s2, s3, zeta, eta1, eta2, ga, gb, k1, k_2)
            xs[:] = x + 0.5 * h * k_2
            kern(t + 0.5 * h, xs, l, al, be, vl, ac, ps, dps, ddps, p, v, q, dq, P, F, tau, e1, s1, s2, s3, zeta, eta1, eta2, ga, gb, k1, k_3)
            xs[:] = x + h * k_3
            kern(t + h, xs, l, al, be, vl, ac, ps, dps, ddps, p, v, q, dq, P, F, tau, e1, s1, s2, s3, zeta, eta1, eta2, ga, gb, k1, k_4)
            x += (h / 6.0) * (k_1 + 2.0 * (k_2 + k_3) + k_4)
        return x

    ys = tuple(np.empty(s) for s in sizes)
    loop(x0.copy(), 10, 1e-3, k.params, ys)  # compile
    x = x0.copy()
    return timed(lambda: loop(x, steps, 1e-3, k.params, ys))


def host_loop(host: Path, fmu: Path, tmp: Path, kind: str, steps: int) -> float:
    import fmpy
    from fmpy import read_model_description

    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(tmp / "x")
    lib = tmp / "x" / "binaries" / fmpy.platform / f"ctrl{fmpy.sharedLibraryExtension}"
    md = read_model_description(str(fmu))
    f = next(v for v in md.modelVariables if v.name == "F")
    cmd = [str(host), str(lib), md.guid, kind, "0.001", str(steps), "38", str(f.valueReference)]
    t = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--stop", type=float, default=20.0)
    ap.add_argument("--steps", type=int, default=20000)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        sc = load_scenario("paper_iv_a")
        block = dict(sc.built.blocks)["f1.ctrl"]
        t0 = time.perf_counter()
        fmu = export_block(sc, "f1.ctrl", tmp / "ctrl.fmu", 2)
        t_export = time.perf_counter() - t0
        pm = port_map(block)
        lay = layer(tmp)
        configs = {"native": (ROOT / "scenarios" / "paper_iv_a.yaml", [])}
        for kind in ("me", "cs"):
            spec = {"type": "fmu", "params": {"path": str(fmu), "kind": kind, "port_map": pm}}
            configs[f"f1.ctrl as FMU ({kind.upper()})"] = (lay, ["f1.ctrl=" + json.dumps(spec)])
        stop = [f"time.stop={a.stop}"]
        loaded = {k: (str(p), [*stop, *s]) for k, (p, s) in configs.items()}
        for p, s in loaded.values():
            run_scenario(p, s)  # warm
        best = {k: float("inf") for k in loaded}
        for _ in range(a.repeats):
            for k, (p, s) in loaded.items():
                sc_k = load_scenario(p, s)
                best[k] = min(best[k], timed(lambda sc_k=sc_k: run_scenario(sc_k)))
        n_steps = round(a.stop / 1e-3)
        print(f"export of f1.ctrl (numba compile + link): {t_export:.1f} s")
        print(f"Section IV-A, {a.stop:g} s at 1 ms, compiled, warm, best of {a.repeats}:")
        for k, v in best.items():
            extra = "" if k == "native" else f"  (+{(v - best['native']) / n_steps * 1e6:.2f} us per step)"
            print(f"  {k:28s} {v * 1e3:8.1f} ms  {v / best['native']:.2f}x{extra}")
        x0, u0 = _initial_point(sc, "f1.ctrl")
        exe = tmp / "fmi2_host"
        subprocess.run([find_compiler(), "-O2", "-std=c99", f"-I{fmi_headers()}", str(FMUS_DIR / "testhost" / "fmi2_host.c"),
                        "-o", str(exe), "-ldl", "-lm"], check=True)
        numba_loop(block, x0, u0, 100)
        n = a.steps
        t_nb = min(numba_loop(block, x0, u0, n) for _ in range(a.repeats))
        t_me = min(host_loop(exe, fmu, tmp, "me", n) for _ in range(a.repeats))
        t_cs = min(host_loop(exe, fmu, tmp, "cs", n) for _ in range(a.repeats))
        print(f"the controller alone, RK4 at 1 ms, {n} steps (4 evaluations a step), best of {a.repeats}:")
        print(f"  kernel in a numba loop              {t_nb / n * 1e6:7.2f} us per step")
        print(f"  exported FMU, C host, ME            {t_me / n * 1e6:7.2f} us per step  ({t_me / t_nb:.2f}x; "
              "includes the host's process start and printing one output per step)")
        print(f"  exported FMU, C host, CS (doStep)   {t_cs / n * 1e6:7.2f} us per step  ({t_cs / t_nb:.2f}x)")


if __name__ == "__main__":
    main()

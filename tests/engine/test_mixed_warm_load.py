"""The warm start of the compiled path (issue 14): a fresh process loads numba's cached machine
code without numba's compile-time registries (``quadform.compiled.fast_load``) and BLAS without
all of scipy.linalg (``_preload_blas``), with the same results. No timing assertions
(tools/bench_startup.py measures the start-up)."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

import quadform
from tests.support.paths import ROOT

#: modules numba imports only when it prepares to compile (``BaseContext.refresh``)
REGISTRIES = ("numba.np.random.generator_methods", "numba.np.polynomial.polynomial_functions", "numba.typed.typeddict")

CHILD = """
import json, sys
import quadform
res = quadform.run(sys.argv[1], ["time.stop=0.5"])
print(json.dumps({"engine": res.meta["engine"], "data": res.data.tolist(),
                  "registries": [m for m in sys.argv[2:] if m in sys.modules],
                  "scipy_linalg": "scipy.linalg" in sys.modules}))
"""


def fresh_run(name: str) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, name, *REGISTRIES], capture_output=True, text=True, check=True,
                         cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_fresh_process_loads_the_cached_code_without_the_compile_registries():
    here = quadform.run("paper_iv_a", ["time.stop=0.5"])
    assert here.meta["engine"] == "compiled"
    # a first fresh process compiles into (or loads from) the cache: the function ``here`` may come
    # from this process's memory, compiled by an earlier test into another cache folder
    fresh_run("paper_iv_a")
    child = fresh_run("paper_iv_a")
    assert child["engine"] == "compiled"
    assert child["registries"] == []  # numba did not prepare to compile
    assert child["scipy_linalg"] is False  # np.dot's BLAS found without importing scipy.linalg
    assert np.array_equal(np.array(child["data"]), here.data)


def test_after_a_fast_load_the_same_process_still_compiles_new_diagrams(tmp_path):
    """A fast load (hover_pd, warm cache), then a diagram compiled in a new cache folder: the full
    numba initialisation runs then, as usual."""
    code = """
import json, os, sys
import quadform
from quadform import Diagram, Simulator, SolverOptions
from quadform.stdblocks import Constant
from tests.engine.test_mixed import Plant
a = quadform.run("hover_pd", ["time.stop=0.1"])
os.environ["QUADFORM_CACHE"] = sys.argv[1]  # nothing cached there: compiles
d = Diagram("after_fast_load")
d.add(Constant("c", value=3.0, unit="1"))
d.add(Plant("plant"))
d.connect("c.y", "plant.u")
b = Simulator(d.build(), SolverOptions(t_stop=0.1, dt=1e-3)).run()
print(json.dumps([a.meta["engine"], b.meta["engine"], b.meta["engine_cache"], float(b["plant.x"][-1])]))
"""
    quadform.run("hover_pd", ["time.stop=0.1"])  # warm
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, check=True,
                         cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    a, b, cache, x = json.loads(out.stdout.strip().splitlines()[-1])
    assert a == b == "compiled" and cache.startswith(str(tmp_path)) and x > 0

"""Cached code loaded without importing numba's own modules for its environments (issue 14,
fresh-process start; ``quadform.lazyenv``).

A kernel that reshapes an array calls numba's ``normalize_reshape_value`` (``numba.np.arrayobj``)
and ``np.dot``'s checks (``numba.np.linalg``). One process compiles two such functions into
numba's cache; a fresh one loads them as a warm run does (``kernelcache.load_cached``): the code
runs and raises as compiled -- the ``ValueError`` comes from inside the helper whose environment
was deferred -- without those modules imported; ``complete`` (what a compile does first) then
imports them and fills in the globals, and a new compile in that process works."""
from __future__ import annotations

import json
import textwrap

from tests.support.numbaproc import run_fresh

KERNELS = textwrap.dedent("""
    import numpy as np
    from numba import njit

    @njit(cache=True)
    def row_sum(a, w, out):
        m = a.reshape((3, 3))
        np.dot(m, w, out)
        return out[0] + out[1] + out[2]

    @njit(cache=True)
    def bad_reshape(a):
        return a.reshape((2, 5))[0, 0]
    """)

LOAD = textwrap.dedent("""
    import json, sys
    import numpy as np
    from numba import types
    import lazykernels as k
    from quadform import kernelcache, lazyenv

    arr = types.Array(types.float64, 1, "C")
    loaded = [kernelcache.load_cached(k.row_sum, (arr, arr, arr)) is not None,
              kernelcache.load_cached(k.bad_reshape, (arr,)) is not None]
    a, w, out = np.arange(9.0), np.array([1.0, 2.0, 3.0]), np.zeros(3)
    total = k.row_sum(a, w, out)
    try:
        k.bad_reshape(np.arange(9.0))
        raised = None
    except ValueError as e:
        raised = str(e)
    before = {m: m in sys.modules for m in ("numba.np.arrayobj", "numba.np.linalg")}
    pending = sorted(set(lazyenv.pending().values()))
    envs = list(lazyenv._deferred)
    from numba.core.environment import Environment
    done = lazyenv.complete()
    import numba.np.arrayobj as arrayobj
    filled = all(Environment._memo[name].globals.get("normalize_reshape_value") is arrayobj.normalize_reshape_value
                 for name in envs if "arrayobj" in name)
    from numba import njit
    again = njit(lambda b: b.reshape((3, 3))[2, 2])(np.arange(9.0))
    print(json.dumps({"loaded": loaded, "compiled": sum(k.row_sum.stats.cache_misses.values()) + sum(k.bad_reshape.stats.cache_misses.values()), "total": total,
                      "out": out.tolist(), "raised": raised, "before": before, "pending": pending,
                      "done": done, "filled": filled, "after": "numba.np.arrayobj" in sys.modules,
                      "again": again, "row_sum_again": k.row_sum(a, w, out)}))
    """)


def test_cached_code_runs_without_numbas_modules_and_complete_fills_them_in(tmp_path):
    (tmp_path / "lazykernels.py").write_text(KERNELS)
    run_fresh("import numpy as np, lazykernels as k\n"
              "k.row_sum(np.arange(9.0), np.ones(3), np.zeros(3))\n"
              "try:\n    k.bad_reshape(np.arange(9.0))\nexcept ValueError:\n    pass\n", tmp_path)
    got = json.loads(run_fresh(LOAD, tmp_path).strip().splitlines()[-1])
    assert got["loaded"] == [True, True] and got["compiled"] == 0  # both from the cache
    # [[0,1,2],[3,4,5],[6,7,8]] @ [1,2,3] = [8, 26, 44]: exact in floating point
    assert got["out"] == [8.0, 26.0, 44.0] and got["total"] == 78.0
    assert got["raised"] == "total size of new array must be unchanged"  # raised by the deferred helper
    assert got["before"] == {"numba.np.arrayobj": False, "numba.np.linalg": False}
    assert got["pending"] == ["numba.np.arrayobj", "numba.np.linalg"]
    assert got["done"] >= 2 and got["filled"] and got["after"]
    assert got["again"] == 8.0 and got["row_sum_again"] == 78.0

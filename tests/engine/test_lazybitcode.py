"""Cached code loaded without parsing its bitcode until something links it (issue 14,
fresh-process start; ``quadform.lazybitcode``).

One process compiles two functions into numba's cache, one calling the other. A fresh one loads
them as a warm run does (``kernelcache.load_cached``). Both then run, and their addresses are
found, with neither library's bitcode parsed. A new compile that calls one of them links it,
which parses that library's bitcode. An unknown name asked of the engine parses the rest. After
that, the names recorded from the object code are among those numba records from the bitcode."""
from __future__ import annotations

import json
import textwrap

from quadform.lazybitcode import defined_symbols
from tests.support.numbaproc import run_fresh

KERNELS = textwrap.dedent("""
    from numba import njit

    @njit(cache=True)
    def affine(x):
        return 2.0 * x + 1.0

    @njit(cache=True)
    def first_affine_plus_sum(a):
        return affine(a[0]) + a.sum()
    """)

LOAD = textwrap.dedent("""
    import json
    import numpy as np
    from numba import njit, types
    import bckernels as k
    from quadform import kernelcache, lazybitcode

    recorded = []  # the names read from each library's object code, as the load reads them
    read = lazybitcode.defined_symbols
    lazybitcode.defined_symbols = lambda obj: recorded.append(read(obj)) or recorded[-1]
    arr = types.Array(types.float64, 1, "C")
    cres = [kernelcache.load_cached(k.affine, (types.float64,)), kernelcache.load_cached(k.first_affine_plus_sum, (arr,))]
    libs = [c.library for c in cres]
    out = {"loaded": [c is not None for c in cres],
           "compiled": sum(k.affine.stats.cache_misses.values()) + sum(k.first_affine_plus_sum.stats.cache_misses.values()),
           "values": [k.affine(2.0), k.first_affine_plus_sum(np.array([1.0, 2.0, 3.0]))],
           "addresses": [bool(c.library.get_pointer_to_function(c.fndesc.llvm_func_name)) for c in cres],
           "unparsed": ["_qf_bitcode" in lib.__dict__ for lib in libs], "waiting": lazybitcode.waiting()}
    # a new function that calls affine links affine's library: its bitcode is parsed then
    affine = k.affine
    out["linked"] = njit(lambda v: affine(v) * 3.0)(4.0)
    out["unparsed_after_link"] = ["_qf_bitcode" in lib.__dict__ for lib in libs]
    engine = libs[0]._codegen._engine
    out["unknown_name"] = engine.is_symbol_defined("no_such_symbol_anywhere")
    out["waiting_after"] = lazybitcode.waiting()
    out["subset"] = []
    for lib, ours in zip(libs, recorded):
        mod = lib._shared_module
        numbas = {g.name for gs in (mod.functions, mod.global_variables) for g in gs if not g.is_declaration}
        out["subset"].append([bool(ours), ours <= numbas, all(engine.is_symbol_defined(n) for n in numbas)])
    print(json.dumps(out))
    """)


def test_cached_code_runs_before_its_bitcode_is_parsed_and_a_link_parses_it(tmp_path):
    (tmp_path / "bckernels.py").write_text(KERNELS)
    run_fresh("import numpy as np, bckernels as k\nk.affine(1.0)\nk.first_affine_plus_sum(np.ones(3))\n", tmp_path)
    got = json.loads(run_fresh(LOAD, tmp_path).strip().splitlines()[-1])
    assert got["loaded"] == [True, True] and got["compiled"] == 0  # both from the cache
    assert got["values"] == [5.0, 9.0]  # 2*2+1; (2*1+1) + (1+2+3): exact in floating point
    assert got["addresses"] == [True, True]  # found by the names of the object code
    assert got["unparsed"] == [True, True] and got["waiting"] == 2  # ... with no bitcode parsed
    assert got["linked"] == 27.0  # (2*4+1)*3, affine's library linked into the new compile
    assert got["unparsed_after_link"] == [False, True]
    assert got["unknown_name"] is False and got["waiting_after"] == 0  # a miss parsed the rest
    assert got["subset"] == [[True, True, True], [True, True, True]]


def test_defined_symbols_reads_only_elf64_little_endian_objects():
    assert defined_symbols(b"\xcf\xfa\xed\xfe" + bytes(60)) is None  # Mach-O
    assert defined_symbols(b"\x7fELF\x01\x01" + bytes(58)) is None  # 32-bit
    assert defined_symbols(b"\x7fELF\x02\x01" + bytes(10)) is None  # truncated

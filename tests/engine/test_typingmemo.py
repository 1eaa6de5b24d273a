"""numba's call typing remembered per (function type, flags, argument types) (issue 14, cold
start; ``quadform.typingmemo``): the same code as without it, the same bits, and it is used.

Each side compiles Section IV-A's trampolines and loop in a fresh process with its own empty
cache, one with the memo and one without (``QUADFORM_TYPING_MEMO=0``); the LLVM IR numba
generated for every trampoline and the loop must be the same text (but the counter numba puts
in its symbols' names), and the runs the same bits. In this process: a helper called from
compiles with other flags keeps each caller's error model. No timing assertions
(tools/bench_cold.py times the cold start)."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from quadform import typingmemo
from tests.support.paths import ROOT

CHILD = r"""
import hashlib, json, re, sys
import quadform
from quadform import kernelcache, typingmemo
res = quadform.run("paper_iv_a", ["time.stop=0.2"])
loops = [(m.chunk.py_func, m.chunk) for name, m in list(sys.modules.items()) if name.startswith("quadform_generated_")]
ir = {}
for fn, d in [*kernelcache._dispatchers.items(), *loops]:
    for sig, text in d.inspect_llvm().items():
        # numba's symbols hold a counter of the functions it compiled (``tramp$20``, mangled B3v20B),
        # which also counts the templates' failed attempts the memo does not repeat
        text = re.sub(r"B[0-9]+v[0-9]+B", "B_v_B", text)
        ir[f"{fn.__module__}.{fn.__qualname__}{sig}"] = hashlib.sha256(text.encode()).hexdigest()
print(json.dumps({"engine": res.meta["engine"], "data": res.data[-1].tolist(), "ir": ir,
                  "installed": bool(typingmemo._installed), "stats": typingmemo.stats,
                  "compiled": kernelcache.stats["compiled"], "loops": len(loops)}))
"""


def child(cache, memo: bool) -> dict:
    env = {**os.environ, "QUADFORM_CACHE": str(cache), typingmemo.ENV: "1" if memo else "0",
           "QUADFORM_COMPILE_HELPER": "0", "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, check=True, cwd=ROOT, env=env)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    root = tmp_path_factory.mktemp("typingmemo")
    return child(root / "with", memo=True), child(root / "without", memo=False)


def test_the_memo_generates_the_same_code_and_bits(both):
    memo, plain = both
    assert memo["engine"] == plain["engine"] == "compiled"
    assert memo["compiled"] == plain["compiled"] >= 5  # every trampoline of IV-A compiled on each side
    assert memo["loops"] == plain["loops"] == 1
    assert memo["ir"].keys() == plain["ir"].keys() and len(memo["ir"]) == memo["compiled"] + 1
    differ = [k for k in memo["ir"] if memo["ir"][k] != plain["ir"][k]]
    assert differ == []
    assert np.array_equal(memo["data"], plain["data"])


def test_the_memo_answers_most_calls_and_can_be_turned_off(both):
    memo, plain = both
    assert memo["installed"] and not plain["installed"]
    assert plain["stats"] == {"hits": 0, "resolved": 0}
    # the proposed controller alone resolves ~2,500 calls, ~170 of them distinct
    assert memo["stats"]["hits"] > 2 * memo["stats"]["resolved"] > 0


def _installed_here() -> None:
    from quadform.compiled import _prepare_compile

    _prepare_compile()
    if not typingmemo._installed:
        pytest.skip("QUADFORM_TYPING_MEMO=0 in this environment")


def test_a_helper_keeps_the_error_model_of_each_caller():
    """An @overload's implementation is compiled with the flags of its caller's compile: a memo
    hit must hand back the one for these flags, not the one the last resolution left behind."""
    import numba
    from numba.extending import register_jitable

    _installed_here()

    @register_jitable
    def ratio(a, b):
        return a / b

    @numba.njit
    def python_first(a, b):  # error_model="python": a / 0.0 raises
        return ratio(a, b)

    @numba.njit(error_model="numpy")
    def numpy_model(a, b):  # a / 0.0 is inf
        return ratio(a, b)

    @numba.njit
    def python_again(a, b):
        return ratio(a, b)

    with pytest.raises(ZeroDivisionError):
        python_first(1.0, 0.0)
    assert numpy_model(1.0, 0.0) == np.inf
    hits = typingmemo.stats["hits"]
    with pytest.raises(ZeroDivisionError):  # the memo's answer for python_first's flags
        python_again(1.0, 0.0)
    assert typingmemo.stats["hits"] > hits


def test_a_failed_resolution_is_not_remembered():
    """A call numba cannot type raises its typing error every time and leaves nothing in the memo."""
    import numba
    from numba.core.errors import TypingError

    _installed_here()

    @numba.njit
    def bad(x):
        return x + "a"

    before = dict(typingmemo.stats)
    for _ in range(2):
        with pytest.raises(TypingError, match="add"):
            bad(1.0)
    assert typingmemo.stats == before

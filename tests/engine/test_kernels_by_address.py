"""``solver.kernels: by_address`` (issue 14, the default): kernels compiled once per argument types
with their trampolines, cached on disk apart from any diagram (``quadform.kernelcache``) and
called by address from the loop (``quadform.kcall``). The results are the same bits as with the
kernels compiled into the loop (``inline``); a second process compiles no kernel; an edit of a
helper in another file recompiles. No timing assertions (tools/bench.py measures the compile
times)."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import quadform
from quadform.compiled import generated_source
from quadform.errors import ParamError, ScenarioError
from quadform.integrators import SolverOptions
from quadform.kernelcache import dependencies
from tests.support.paths import ROOT

BY_ADDRESS = ["solver.kernels=by_address"]
INLINE = ["solver.kernels=inline"]


@pytest.mark.parametrize("name, stop", [("paper_iv_a", 1.0), ("paper_iv_b", 0.3), ("hover_pd", 1.0),
                                        ("paper_iv_a_rbsmc", 0.5), ("paper_iv_a_fmu", 0.3)])
def test_by_address_gives_the_bits_of_the_inlined_kernels(name, stop):
    inline = quadform.run(name, [f"time.stop={stop}", *INLINE])
    linked = quadform.run(name, [f"time.stop={stop}"])  # the default
    assert inline.meta["engine"] == linked.meta["engine"] == "compiled"
    assert np.array_equal(inline.data, linked.data)
    assert json.dumps(inline.summary, sort_keys=True, default=str) == json.dumps(linked.summary, sort_keys=True, default=str)


def test_the_loop_calls_the_kernels_by_address_and_returns_once():
    sc = quadform.load_scenario("paper_iv_a")
    src = generated_source(sc.simulator([]))
    assert "kcall(A[" in src and "K3_out(" not in src  # no kernel compiled into the loop
    # one exit: early ends break out of the loops (quadform.compiled._single_exit)
    assert [ln.strip() for ln in src.splitlines() if ln.strip() == "return"] == []
    inline = generated_source(quadform.load_scenario("paper_iv_a", INLINE).simulator([]))
    assert "kcall(" not in inline and "K3_out(" in inline


def test_the_helpers_a_kernel_calls_are_its_dependencies():
    from blocks.proposed import proposed_kernel

    files = {os.path.basename(f) for f in dependencies(proposed_kernel)}
    assert "proposed.py" in files
    assert len(files) > 1, files  # helpers of other modules (formation geometry, RBF, ...)


def test_an_unknown_kernels_setting_is_a_clear_error():
    with pytest.raises(ScenarioError, match="solver.kernels: expected 'by_address' or 'inline', got 'shared'") as e:
        quadform.run("hover_pd", ["solver.kernels=shared"])
    assert "\n" not in str(e.value)
    with pytest.raises(ParamError, match="solver: kernels must be one of by_address, inline, got 'shared'"):
        SolverOptions(t_stop=1.0, dt=0.01, kernels="shared").validate()


def test_a_call_whose_types_differ_from_the_kernels_is_a_typing_error():
    import numba
    from numba.core.errors import TypingError

    from quadform.kcall import kcall
    from quadform.kernelcache import type_tag

    wrong = type_tag((numba.float64,))

    @numba.njit
    def f(addr, x):
        return kcall(addr, wrong, "fa", (), 1.0, x)

    with pytest.raises(TypingError, match="the kernel was compiled for tag"):
        f(0, np.zeros(3))


CHILD = """
import json, sys
import quadform
from quadform import kernelcache
res = quadform.run(sys.argv[1], ["time.stop=0.2", "solver.kernels=by_address"])
print(json.dumps({"engine": res.meta["engine"], "data": res.data[-1].tolist(), **kernelcache.stats}))
"""


def child(name: str, cache: str, extra_path: str = "") -> dict:
    env = {**os.environ, "QUADFORM_CACHE": cache, "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), extra_path) if p)}
    out = subprocess.run([sys.executable, "-c", CHILD, name], capture_output=True, text=True, check=True, cwd=ROOT, env=env)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_second_process_and_another_diagram_compile_no_kernel(tmp_path):
    first = child("paper_iv_a", str(tmp_path))
    assert first["compiled"] > 0 and first["loaded"] == 0
    assert list((tmp_path / "kernels").glob("*.nbi"))  # numba's index files, in $QUADFORM_CACHE
    assert list(tmp_path.glob("nrt_*.pkl"))  # numba's runtime library, loaded by the next process (initialize_runtime)
    again = child("paper_iv_a", str(tmp_path))
    assert again == {**first, "compiled": 0, "loaded": first["compiled"], "compiled_names": [], "helper": 0}
    other = child("paper_iv_b", str(tmp_path))  # a new diagram: the kernels IV-A compiled are loaded
    assert other["engine"] == "compiled" and other["loaded"] > 0
    assert not set(other["compiled_names"]) & set(first["compiled_names"]), other["compiled_names"]


KERNEL = '''
import numpy as np

from quadform import Block, Param
from quadform.kernel import Kernel
from qf_dep_helper import rate


def decay_output(t, x, P, y):
    y[0] = x[0]
    return 0


def decay_derivatives(t, x, P, dx):
    dx[0] = rate(P[0]) * x[0]
    return 0


class Decay(Block):
    """x' = rate(k) x, x(0) = 1: its kernel calls a helper of another module."""

    params = (Param("k", "float", 1.0, "decay constant"),)

    def setup(self, p):
        self.add_output("y", (), "1", depends=())
        self.declare_state([1.0], ["x"])

    def output(self, t, x, u, p):
        y = np.zeros(1)
        decay_output(t, x, (float(p.k),), y)
        return (y[0],)

    def derivatives(self, t, x, u, p):
        dx = np.zeros(1)
        decay_derivatives(t, x, (float(p.k),), dx)
        return dx

    def kernel(self):
        return Kernel((float(self.p.k),), output=decay_output, derivatives=decay_derivatives)
'''
HELPER = '''
from quadform.kernel import jitable


@jitable
def rate(k):
    return -{factor} * k
'''
SCENARIO = '''
name: decay
time: {{stop: 1.0, step: 0.01}}
solver: {{kernels: by_address}}
blocks:
  d: {{type: "qf_dep_kernel:Decay", params: {{k: 1.0}}}}
'''


def test_an_edit_of_a_helper_in_another_file_recompiles_the_kernel(tmp_path):
    mods, cache = tmp_path / "mods", tmp_path / "cache"
    mods.mkdir()
    (mods / "qf_dep_kernel.py").write_text(KERNEL)
    (mods / "scenario.yaml").write_text(SCENARIO.format())
    results = []
    for factor in (1.0, 2.0):
        (mods / "qf_dep_helper.py").write_text(HELPER.format(factor=factor))
        got = child(str(mods / "scenario.yaml"), str(cache), str(mods))
        assert got["engine"] == "compiled" and got["compiled"] > 0  # the edit invalidated the cached kernel
        results.append(got["data"])
    t = 0.2
    assert results[0][-1] == pytest.approx(np.exp(-1.0 * t), rel=1e-8)  # RK4 at h = 0.01: error ~1e-10
    assert results[1][-1] == pytest.approx(np.exp(-2.0 * t), rel=1e-8)


def test_the_cache_follows_the_sources_contents_not_their_paths(tmp_path):
    """The same sources elsewhere (a moved checkout, another venv) hit the cached kernel, and two
    versions of a helper keep their own entries: neither evicts the other."""
    cache = str(tmp_path / "cache")

    def sources(folder: str, factor: float) -> str:
        mods = tmp_path / folder
        mods.mkdir()
        (mods / "qf_dep_kernel.py").write_text(KERNEL)
        (mods / "qf_dep_helper.py").write_text(HELPER.format(factor=factor))
        (mods / "scenario.yaml").write_text(SCENARIO.format())
        return str(mods)

    here, moved, edited = sources("here", 1.0), sources("moved", 1.0), sources("edited", 2.0)
    first = child(f"{here}/scenario.yaml", cache, here)
    assert first["compiled"] > 0
    assert child(f"{moved}/scenario.yaml", cache, moved)["compiled"] == 0
    other = child(f"{edited}/scenario.yaml", cache, edited)
    assert other["compiled"] > 0 and other["data"] != first["data"]
    back = child(f"{here}/scenario.yaml", cache, here)
    assert back["compiled"] == 0 and back["data"] == first["data"]


def test_only_module_level_kernels_with_a_source_file_are_called_by_address():
    from blocks.proposed import proposed_kernel
    from quadform.kernelcache import can_call_by_address

    def make(k):
        def closure_output(t, x, P, y):
            y[0] = k
            return 0
        return closure_output

    assert can_call_by_address(proposed_kernel)
    assert not can_call_by_address(make(1.0))  # two closures of one def: one source, other values
    namespace: dict = {}
    exec("def generated(t, x, P, y):\n    return 0\n", namespace)
    assert not can_call_by_address(namespace["generated"])  # no source file (as the FMU kernels)


# -- the kernel's body transplanted into its trampoline, or inlined by numba where it does not fit --
def leak_output(t, x, P, y):
    """y = x: a kernel whose local name is one of the trampoline's own (qf_T)."""
    qf_T = x[0]
    y[0] = qf_T
    return 0


def leak_derivatives(t, x, P, dx):
    """x' = -k x (a local named as the trampoline's floats: not transplanted either)."""
    qf_f0 = P[0]
    dx[0] = -qf_f0 * x[0]
    return 0


class Leak(quadform.Block):
    type_name = "test_leak"

    def setup(self, p):
        self.add_output("y", (), "1", depends=())
        self.declare_state([1.0], ["x"])

    def output(self, t, x, u, p):
        y = np.empty(1)
        leak_output(t, x, (0.7,), y)
        return (y[0],)

    def derivatives(self, t, x, u, p):
        dx = np.empty(1)
        leak_derivatives(t, x, (0.7,), dx)
        return dx

    def kernel(self):
        from quadform.kernel import Kernel

        return Kernel((0.7,), output=leak_output, derivatives=leak_derivatives)


def _trampoline_header(fn, layout):
    from quadform import kernelcache

    tramp = kernelcache.trampoline(fn, layout)
    with open(tramp.__code__.co_filename) as f:
        return f.readline()


def test_the_shipped_kernels_bodies_are_their_trampolines_own():
    from quadform import kernelcache
    from quadform.compiled import Plan

    for name in ("paper_iv_a", "paper_iv_a_rbsmc", "paper_iv_b"):
        plan = Plan(quadform.load_scenario(name).simulator([]))
        assert {"proposed_kernel", "rbsmc_kernel"} & {fn.__qualname__ for fn, *_ in plan.addr_calls}
        for fn, layout, _, ptype in plan.addr_calls:
            tramp = kernelcache.trampoline(fn, layout, ptype)
            with open(tramp.__code__.co_filename) as f:
                src = f.read()
            assert "the kernel's body transplanted" in src.splitlines()[0], (name, fn.__qualname__)
            assert "/" not in src.split("\n\n\n")[0]  # no path in the header: the stamp hashes the text


def test_a_kernel_that_does_not_fit_is_inlined_by_numba_with_the_same_bits():
    assert "the kernel inlined" in _trampoline_header(leak_output, "fvPv")
    assert "the kernel inlined" in _trampoline_header(leak_derivatives, "fvPv")
    from blocks.proposed import proposed_kernel

    assert "the kernel's body transplanted" in _trampoline_header(proposed_kernel, "fvfffvvfffvvvvPvvvvvvvvvvvvv")
    d = quadform.Diagram("leak")
    d.add(Leak("b"))
    opts = {"t_stop": 0.5, "dt": 1e-3}
    compiled = quadform.Simulator(d.build(), SolverOptions(engine="compiled", **opts)).run()
    python = quadform.Simulator(d.build(), SolverOptions(engine="python", **opts)).run()
    assert compiled.meta["engine"] == "compiled" and np.array_equal(compiled.data, python.data)
    assert compiled.data[-1, 0] == pytest.approx(np.exp(-0.7 * 0.5), rel=1e-12)

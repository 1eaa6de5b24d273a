"""Run images (``quadform.runimage``, issue 14: the fresh-process overhead): a run that had numba
writes the machine code of its loop and trampolines; the next process loads it with llvmlite
alone, without importing numba, and gets the bits of numba's own load. A damaged image, one
compiled for another host, or one whose code needs a symbol this process lacks is refused and
the run is left to numba. No timing assertions (tools/bench_startup.py times it)."""
from __future__ import annotations

import json
import os
import pickle
from pathlib import Path

import numpy as np
import pytest

from quadform import runimage, versions
from quadform.elfsyms import symbols
from tests.support.numbaproc import run_fresh

CHILD = """
import json, os, sys
import quadform
from quadform import kernelcache, runimage
res = quadform.run("hover_pd", ["time.stop=0.3"])
print(json.dumps({"engine": res.meta["engine"], "numba": "numba" in sys.modules, "data": res.data.tolist(),
                  "image": runimage.stats, "compiled": kernelcache.stats["compiled"]}))
"""


def child(folder: Path, code: str = CHILD, **env: str) -> dict:
    """The JSON line ``code`` prints in a fresh process with ``env`` set."""
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        return json.loads(run_fresh(code, folder).strip().splitlines()[-1])
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@pytest.fixture(scope="module")
def warm(tmp_path_factory) -> tuple[Path, dict, dict]:
    """A cache after a cold run (which wrote the image) and a second process's run from it."""
    folder = tmp_path_factory.mktemp("runimage")
    cold = child(folder)
    again = child(folder)
    return folder, cold, again


def _image(folder: Path) -> Path:
    found = list((folder / "qf" / "images").glob("run_*.pkl"))
    assert len(found) == 1, found
    return found[0]


def test_a_warm_process_runs_the_image_without_numba_with_numbas_bits(warm):
    folder, cold, again = warm
    assert cold["engine"] == "compiled" and cold["compiled"] > 0 and cold["image"]["saved"] == 1
    assert again["image"] == {"loaded": 1, "saved": 0, "refused": []}
    assert again["numba"] is False and again["compiled"] == 0
    by_numba = child(folder, QUADFORM_RUN_IMAGE="0")  # numba's own load of the same cache
    assert by_numba["numba"] is True and by_numba["image"]["loaded"] == 0
    assert np.array_equal(np.array(again["data"]), np.array(by_numba["data"]))
    assert np.array_equal(np.array(again["data"]), np.array(cold["data"]))


def test_a_damaged_image_is_refused_and_numba_runs(warm, tmp_path):
    folder, cold, _ = warm
    path = _image(folder)
    good = path.read_bytes()
    try:
        path.write_bytes(good[: len(good) // 2])
        got = child(folder)
    finally:
        path.write_bytes(good)
    assert got["image"]["loaded"] == 0 and got["image"]["refused"] and got["numba"] is True
    assert np.array_equal(np.array(got["data"]), np.array(cold["data"]))


def _object_needing(symbol: str) -> bytes:
    """An ELF object of a function calling an external ``symbol`` (what a third-party C helper
    missing from this process would leave undefined)."""
    from llvmlite import binding as ll

    ll.initialize_native_target()
    ll.initialize_native_asmprinter()
    mod = ll.parse_assembly(f"""
declare i64 @{symbol}(i64)
define i64 @qf_calls_it(i64 %x) {{
  %r = call i64 @{symbol}(i64 %x)
  ret i64 %r
}}""")
    mod.triple = ll.get_process_triple()
    tm = ll.Target.from_triple(ll.get_process_triple()).create_target_machine(reloc="static", codemodel="jitdefault")
    return tm.emit_object(mod)


def test_the_elf_symbols_are_read():
    obj = _object_needing("qf_no_such_symbol")
    defined, undefined = symbols(obj)
    assert "qf_calls_it" in defined and "qf_no_such_symbol" in undefined
    assert "qf_no_such_symbol" not in defined
    with pytest.raises(ValueError, match="not an ELF64"):
        symbols(b"MZ" + bytes(100))


def test_an_image_needing_a_missing_symbol_or_of_another_host_is_refused(warm):
    folder, _, _ = warm
    data = pickle.loads(_image(folder).read_bytes())
    runimage.stats["refused"].clear()
    missing = {**data, "tramps": [*data["tramps"], (_object_needing("qf_no_such_symbol"), "qf_calls_it")]}
    assert runimage._load(missing) is None  # MCJIT would have aborted the process
    assert "qf_no_such_symbol" in runimage.stats["refused"][-1]
    other = {**data, "host": (data["host"][0], "some-other-cpu", data["host"][2])}
    assert runimage._load(other) is None and runimage.stats["refused"][-1] == "compiled for another host"
    assert runimage._load({**data, "version": -1}) is None


def test_an_image_loads_in_a_process_that_has_numba_too(warm):
    """Here numba is imported (the suite's process): the image's own engine and runtime coexist
    with numba's; the loop's callable and every trampoline address come back."""
    folder, _, _ = warm
    data = pickle.loads(_image(folder).read_bytes())
    img = runimage._load(data)
    assert img is not None and callable(img.loop) and len(img.addresses) == len(data["tramps"]) and all(img.addresses)


def test_images_are_off_with_numba_settings_or_on_request(monkeypatch):
    for k in [k for k in os.environ if k.startswith("NUMBA_")]:
        monkeypatch.delenv(k)
    monkeypatch.delenv(runimage.ENV, raising=False)
    assert runimage.enabled()
    monkeypatch.setenv("NUMBA_CACHE_DIR", "/tmp")  # where numba caches: not what it compiles
    assert runimage.enabled()
    monkeypatch.setenv("NUMBA_OPT", "0")  # numba would compile other code than the image's
    assert not runimage.enabled()
    monkeypatch.delenv("NUMBA_OPT")
    monkeypatch.setenv(runimage.ENV, "0")
    assert not runimage.enabled()


def test_the_versions_read_without_import_are_the_packages_own():
    import llvmlite
    import numba

    assert versions.numba() == numba.__version__ and versions.llvmlite() == llvmlite.__version__


THEN_COMPILE = """
import json, sys
import quadform
from quadform import kernelcache, runimage
first = quadform.run("hover_pd", ["time.stop=0.3"])
before = "numba" in sys.modules
other = quadform.run("hover_pd", ["time.stop=0.3", "solver.kernels=inline"])  # another loop: numba compiles it
again = quadform.run("hover_pd", ["time.stop=0.3"])
print(json.dumps({"before": before, "after": "numba" in sys.modules, "engines": [first.meta["engine"], other.meta["engine"]],
                  "image": runimage.stats["loaded"], "same": bool((first.data == again.data).all()),
                  "inline_same": bool((first.data == other.data).all())}))
"""


def test_a_process_that_ran_an_image_still_compiles_another_diagram(warm):
    """numba imported after the image took its C modules (``runimage._extension``) compiles and
    runs as usual; the image's loop, run again in the same process, gives the same bits."""
    folder, _, _ = warm
    got = json.loads(run_fresh(THEN_COMPILE, folder).strip().splitlines()[-1])
    assert got["before"] is False and got["after"] is True
    assert got["engines"] == ["compiled", "compiled"] and got["image"] == 1 and got["same"]
    assert got["inline_same"]  # kernels compiled into the loop: the same bits (test_kernels_by_address)


FMU_CHILD = """
import json, sys
from pathlib import Path
from quadform import Diagram, Simulator, SolverOptions, kernelcache, runimage
from quadform.fmu.block import FmuBlock
from quadform.fmu.build import build_fmus
from quadform.stdblocks import Constant
before = "numba" in sys.modules
fmu, = build_fmus(fmi="2", out=Path("fmus"), models=["pointmass"])  # built once, then found
d = Diagram("pm_loop")
d.add(Constant("thrust", value=20.0, unit="N"))
d.add(FmuBlock("pm", path=str(fmu), kind="me", port_map={"inputs": {"thrust": "thrust_in"},
               "outputs": {"r": ["body.r_0[1]", "body.r_0[2]", "body.r_0[3]"], "a": ["body.a_0[3]"]}}))
d.connect("thrust.y", "pm.thrust")
res = Simulator(d.build(), SolverOptions(t_stop=0.3, dt=1e-3, engine="compiled")).run()
print(json.dumps({"engine": res.meta["engine"], "before": before, "numba": "numba" in sys.modules,
                  "data": [res["pm.r"].tolist(), res["pm.a"].tolist()], "image": runimage.stats,
                  "compiled": kernelcache.stats["compiled"]}))
"""


def test_a_warm_fmu_plant_runs_the_image_without_numba(tmp_path):
    """A Model Exchange FMU's kernel (``quadform.fmu.kernel``) registers its helpers with numba only
    before numba compiles: a warm run of a diagram with an FMU plant imports no numba either, and
    calls the FMU's C functions from the image's loop with the bits of numba's own load."""
    cold = child(tmp_path, FMU_CHILD)
    assert cold["engine"] == "compiled" and cold["compiled"] > 0 and cold["image"]["saved"] == 1
    again = child(tmp_path, FMU_CHILD)
    assert again["before"] is False and again["numba"] is False, "the warm FMU run imported numba"
    assert again["image"] == {"loaded": 1, "saved": 0, "refused": []} and again["compiled"] == 0
    by_numba = child(tmp_path, FMU_CHILD, QUADFORM_RUN_IMAGE="0")
    assert by_numba["numba"] is True and by_numba["image"]["loaded"] == 0
    assert again["data"] == by_numba["data"] == cold["data"]
    r = np.array(again["data"][0])
    assert r.shape == (301, 3) and np.ptp(r) > 0  # the point mass moved: the FMU was called

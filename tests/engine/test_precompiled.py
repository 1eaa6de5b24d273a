"""Shipped machine code (issue 14, cold start): ``quadform.precompile`` compiles a scenario's loop
and kernel trampolines for a generic CPU into a folder with a manifest; a process with an empty
cache loads them from there (``quadform.kernelcache.shipped``) instead of compiling, with the
bits of a run compiled for this CPU. The run images of that code are shipped too: such a first
run imports no numba (``quadform.runimage``); with images off, numba loads the shipped cache
files. A folder for another numba version, a broken manifest, damaged files or code compiled
from other sources is not used. No timing assertions (tools/bench.py times it)."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import quadform
from quadform.kernelcache import MANIFEST, SHIPPED_ENV
from quadform.precompile import precompile
from tests.engine.test_kernels_by_address import HELPER, KERNEL, SCENARIO
from tests.support.paths import ROOT

CHILD = """
import json, sys
import quadform
from quadform import kernelcache, runimage
res = quadform.run(sys.argv[1], ["time.stop=0.2"])
print(json.dumps({"engine": res.meta["engine"], "data": res.data[-1].tolist(), **kernelcache.stats,
                  "images": runimage.stats["loaded"], "numba": "numba" in sys.modules}))
"""


def child(name: str, cache: Path, shipped: Path | str, extra_path: str = "", images: bool = False) -> dict:
    """A fresh process's run; ``images``: with run images (else numba loads the shipped cache files)."""
    env = {**os.environ, "QUADFORM_CACHE": str(cache), SHIPPED_ENV: str(shipped),
           "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), extra_path) if p)}
    env["QUADFORM_RUN_IMAGE"] = "1" if images else "0"
    out = subprocess.run([sys.executable, "-c", CHILD, name], capture_output=True, text=True, check=True, cwd=ROOT, env=env)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def shipped(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("precompiled")
    manifest = precompile(out, ["hover_pd"])
    assert manifest["magic"][1] == "generic" and manifest["magic"][2] == ""  # code any CPU of the platform runs
    assert manifest["kernels_compiled"] > 0 and manifest["files"] > 0 and manifest["images"] == 1
    assert list(out.glob("paramtypes_*.pkl"))  # the memo a first run plans with, without numba
    return out


def test_an_empty_cache_loads_the_shipped_code_and_gets_the_same_bits(shipped, tmp_path):
    got = child("hover_pd", tmp_path / "cache", shipped)
    assert got["engine"] == "compiled" and got["compiled"] == 0 and got["shipped"] > 1  # the kernels and the loop
    assert not list((tmp_path / "cache").rglob("*.nbi"))  # numba compiled nothing, saved nothing
    here = quadform.run("hover_pd", ["time.stop=0.2"])  # compiled for this CPU (or from this checkout's cache)
    assert np.array_equal(np.array(got["data"]), here.data[-1])


def test_an_empty_cache_runs_the_shipped_image_without_numba_and_gets_the_same_bits(shipped, tmp_path):
    got = child("hover_pd", tmp_path / "cache", shipped, images=True)
    assert got["engine"] == "compiled" and got["images"] == 1 and got["numba"] is False
    assert got["compiled"] == 0 and got["shipped"] == 0  # numba loaded nothing either
    assert not list((tmp_path / "cache").rglob("*.nbi")) and not list((tmp_path / "cache").rglob("run_*.pkl"))
    assert np.array_equal(np.array(got["data"]), quadform.run("hover_pd", ["time.stop=0.2"]).data[-1])


def test_a_damaged_shipped_image_leaves_the_run_to_numbas_shipped_code(shipped, tmp_path):
    damaged = tmp_path / "damaged"
    shutil.copytree(shipped, damaged)
    for f in (damaged / "images").glob("run_*.pkl"):
        f.write_bytes(f.read_bytes()[:200])
    got = child("hover_pd", tmp_path / "cache", damaged, images=True)
    assert got["images"] == 0 and got["numba"] is True and got["compiled"] == 0 and got["shipped"] > 1
    assert np.array_equal(np.array(got["data"]), quadform.run("hover_pd", ["time.stop=0.2"]).data[-1])


def test_a_folder_for_another_numba_or_without_a_manifest_is_not_used(shipped, tmp_path):
    other = tmp_path / "other"
    shutil.copytree(shipped, other)
    m = json.loads((other / MANIFEST).read_text())
    (other / MANIFEST).write_text(json.dumps({**m, "numba": "0.1.0"}))
    assert child("hover_pd", tmp_path / "a", other)["compiled"] > 0
    assert child("hover_pd", tmp_path / "a2", other, images=True)["images"] == 0  # nor its images
    (other / MANIFEST).write_text("{not json")
    got = child("hover_pd", tmp_path / "b", other)
    assert got["compiled"] > 0 and got["shipped"] == 0


def test_a_damaged_shipped_file_is_compiled_again(shipped, tmp_path):
    damaged = tmp_path / "damaged"
    shutil.copytree(shipped, damaged)
    for f in damaged.rglob("*.nbc"):
        f.write_bytes(f.read_bytes()[:100])
    got = child("hover_pd", tmp_path / "cache", damaged)
    assert got["engine"] == "compiled" and got["compiled"] > 0 and got["shipped"] == 0
    assert np.array_equal(np.array(got["data"]), quadform.run("hover_pd", ["time.stop=0.2"]).data[-1])


def test_shipped_code_of_other_sources_is_not_used(tmp_path):
    """Compiled from one version of a helper, then the helper edited: the shipped entries are
    keyed by the sources' contents, so the edited kernel compiles and follows the edit."""
    mods = tmp_path / "mods"
    mods.mkdir()
    (mods / "qf_dep_kernel.py").write_text(KERNEL)
    (mods / "scenario.yaml").write_text(SCENARIO.format())
    (mods / "qf_dep_helper.py").write_text(HELPER.format(factor=1.0))
    env_path = os.environ.get("PYTHONPATH", "")
    os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), str(mods), env_path) if p)  # for the child
    try:
        precompile(tmp_path / "shipped", [str(mods / "scenario.yaml")])
    finally:
        os.environ["PYTHONPATH"] = env_path
    same = child(str(mods / "scenario.yaml"), tmp_path / "c1", tmp_path / "shipped", str(mods))
    assert same["compiled"] == 0 and same["shipped"] > 0
    (mods / "qf_dep_helper.py").write_text(HELPER.format(factor=2.0))
    edited = child(str(mods / "scenario.yaml"), tmp_path / "c2", tmp_path / "shipped", str(mods))
    assert edited["compiled"] > 0
    t = 0.2
    assert same["data"][-1] == pytest.approx(np.exp(-1.0 * t), rel=1e-8)
    assert edited["data"][-1] == pytest.approx(np.exp(-2.0 * t), rel=1e-8)


def test_precompile_of_a_scenario_the_compiled_path_cannot_run_says_so(tmp_path):
    layer = tmp_path / "adaptive.yaml"
    layer.write_text("extends: hover_pd\nsolver: {method: solve_ivp}\n")
    with pytest.raises(RuntimeError, match="adaptive.yaml: the compiled path does not run it: solver method 'solve_ivp'"):
        precompile(tmp_path / "out", [str(layer)])
    assert not (tmp_path / "out" / MANIFEST).exists()  # no folder that looks usable


def test_precompile_into_a_used_folder_keeps_nothing_of_the_earlier_build(shipped, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(shipped, out)
    stale = out / "kernels" / "qft_0000.tramp-0000000000.py311.1.nbc"
    stale.write_bytes(b"an earlier build's")
    manifest = precompile(out, ["hover_pd"])
    assert not stale.exists()
    assert manifest["files"] == sum(1 for _ in out.rglob("*.nb[ic]"))


def test_a_third_follower_runs_from_section_iv_as_shipped_code_compiling_nothing(tmp_path):
    """A wheel user's new formation: Section IV-A with a third follower is IV-A's loop with more
    rows in its schedule (quadform.schedule), so IV-A's shipped loop, trampolines and run image
    serve it: no compile, no numba import, the bits of this checkout's run."""
    out = tmp_path / "precompiled"
    precompile(out, ["paper_iv_a"])
    three = str(ROOT / "tests" / "data" / "three_followers.yaml")
    here = quadform.run(three, ["time.stop=0.2"]).data[-1]
    imaged = child(three, tmp_path / "cache1", out, images=True)
    assert imaged["engine"] == "compiled" and imaged["images"] == 1 and imaged["numba"] is False
    loaded = child(three, tmp_path / "cache2", out)  # no images: numba loads the shipped cache files
    assert loaded["compiled"] == 0 and loaded["shipped"] > 1
    assert not list((tmp_path / "cache2").rglob("*.nbi"))
    for got in (imaged, loaded):
        assert np.array_equal(np.array(got["data"]), here)

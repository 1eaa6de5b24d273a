"""``quadform fmu export``: a compiled block as a native FMU (quadform/fmu/export).

The proposed controller of Section IV-A (f1.ctrl of paper_iv_a) is exported once per FMI version
through the CLI and checked with tools that are not quadform's own: the symbol table of its
library (``nm -D``: no Python), ``fmpy validate``, the C test host of ``fmus/testhost``, ecospy;
closed around the native plant in quadform (the block replaced by an ``fmu`` block in a scenario
layer) it reproduces the native run (Model Exchange: 1e-9).
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from quadform.fmu.build import FMUS_DIR, find_compiler, fmi_headers
from tests.support.cli import one_error_line, quadform
from tests.support.paths import SCENARIOS

KEYS = ("l_d", "alpha_d", "beta_d", "r_a", "r_c")
H = 1e-3


def export(tmp: Path, *args: str) -> Path:
    out = tmp / "ctrl.fmu"
    proc = quadform(["fmu", "export", *args, "-o", out], timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.strip() == str(out)
    return out


@pytest.fixture(scope="module")
def ctrl2(tmp_path_factory) -> Path:
    return export(tmp_path_factory.mktemp("export2"), "paper_iv_a", "--block", "f1.ctrl")


@pytest.fixture(scope="module")
def ctrl3(tmp_path_factory) -> Path:
    return export(tmp_path_factory.mktemp("export3"), "paper_iv_a", "--block", "f1.ctrl", "--fmi", "3")


def extracted(fmu: Path, tmp: Path) -> Path:
    """The FMU's shared library, unpacked into ``tmp``."""
    import fmpy

    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(tmp)
    plat = fmpy.platform if "fmiVersion=\"2.0\"" in (tmp / "modelDescription.xml").read_text() else fmpy.platform_tuple
    return tmp / "binaries" / plat / f"ctrl{fmpy.sharedLibraryExtension}"


def native_block():
    from quadform.scenario import load_scenario

    sc = load_scenario("paper_iv_a")
    return sc, dict(sc.built.blocks)["f1.ctrl"]


# -- the library needs no Python --------------------------------------------------------------
@pytest.mark.skipif(shutil.which("nm") is None, reason="nm (binutils) is not installed")
@pytest.mark.parametrize("fmi", [2, 3])
def test_library_has_no_python_symbols(ctrl2, ctrl3, fmi, tmp_path):
    from quadform.fmu.export import undefined_symbols

    lib = extracted(ctrl2 if fmi == 2 else ctrl3, tmp_path)
    undefined = undefined_symbols(lib)
    assert undefined, "nm listed nothing: not a real check"
    assert {"sin", "cos", "exp", "malloc"} & {s.split("@")[0] for s in undefined}  # libm / libc only
    bad = [s for s in undefined if s.startswith(("Py", "_Py", "numba_", "NRT_"))]
    assert bad == []
    proc = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True, text=True, check=True)
    exported = [ln.split()[-1] for ln in proc.stdout.splitlines() if ln.split()[-2:-1] == ["T"]]
    assert exported and all(s.startswith(f"fmi{fmi}") or s == "qfModelInfo" for s in exported), exported
    ldd = subprocess.run(["ldd", str(lib)], capture_output=True, text=True)
    assert "python" not in ldd.stdout.lower()


# -- the variables ------------------------------------------------------------------------------
def test_variables_ports_units_parameters(ctrl2):
    from fmpy import read_model_description

    md = read_model_description(str(ctrl2))
    v = {x.name: x for x in md.modelVariables}
    _, block = native_block()
    for q in block.inputs:
        names = [q.name] if q.shape == () else [f"{q.name}[{i}]" for i in range(q.size)]
        for n in names:
            assert v[n].causality == "input" and v[n].unit == q.unit
    assert v["tau[2]"].causality == "output" and v["tau[2]"].unit == "N*m"
    assert v["k1_bar"].causality == "parameter" and v["k1_bar"].variability == "fixed" and v["k1_bar"].unit == "1/s"
    assert float(v["k1_bar"].start) == block.p.k1_bar and float(v["l_d"].start) == 6.0
    assert [float(v[f"Lambda1[{i}]"].start) for i in range(3)] == [1.5, 1.5, 1.5]
    assert md.numberOfContinuousStates == block.n_states == 38
    assert v["der(eta_bar1_1)"].derivative is v["eta_bar1_1"]
    assert float(v["cs_step"].start) == H
    # the initial states are the scenario's after its initialisation (eta_bar(0) = the virtual controls)
    assert float(v["x0.eta_bar1_1"].start) != 0.0
    assert md.modelExchange is not None and md.coSimulation is not None


def test_fmi3_vector_ports_are_arrays(ctrl3):
    from fmpy import read_model_description

    md = read_model_description(str(ctrl3))
    v = {x.name: x for x in md.modelVariables}
    assert [int(d.start) for d in v["tau"].dimensions] == [3] and v["tau"].causality == "output" and v["tau"].unit == "N*m"
    assert [int(d.start) for d in v["v_leader"].dimensions] == [3] and v["v_leader"].causality == "input"
    assert v["Lambda1"].causality == "parameter" and str(v["Lambda1"].start).split() == ["1.5"] * 3
    assert v["F"].dimensions == [] and "tau[0]" not in v
    assert md.numberOfContinuousStates == 38


def test_fmi3_arrays_get_and_set(ctrl3, tmp_path):
    """fmi3GetFloat64 / fmi3SetFloat64 with one value reference per array (nValues > nValueReferences)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Model

    md = read_model_description(str(ctrl3))
    vr = {x.name: x.valueReference for x in md.modelVariables}
    fmu = FMU3Model(guid=md.guid, unzipDirectory=extract(str(ctrl3), str(tmp_path / "x")), modelIdentifier="ctrl",
                    instanceName="c")
    fmu.instantiate()
    fmu.enterInitializationMode(startTime=0.0)
    fmu.setFloat64([vr["v"]], [0.1, 0.2, 0.3])
    assert fmu.getFloat64([vr["v"], vr["l"]], nValues=4)[:3] == [0.1, 0.2, 0.3]
    fmu.exitInitializationMode()
    tau = fmu.getFloat64([vr["tau"]], nValues=3)
    assert len(tau) == 3 and all(np.isfinite(tau))
    fmu.terminate()
    fmu.freeInstance()


def test_kind_declares_one_interface(tmp_path):
    from fmpy import read_model_description

    out = export(tmp_path, "hover_pd", "--block", "ctrl", "--kind", "cs")
    md = read_model_description(str(out))
    assert md.coSimulation is not None and md.modelExchange is None


# -- independent tools ----------------------------------------------------------------------------
@pytest.mark.parametrize("fmi", [2, 3])
def test_fmpy_validate(ctrl2, ctrl3, fmi):
    from fmpy.validation import validate_fmu

    path = ctrl2 if fmi == 2 else ctrl3
    assert validate_fmu(str(path)) == []
    fmpy_cli = Path(sys.executable).with_name("fmpy")
    if fmpy_cli.is_file():  # the command line too, as a user runs it
        proc = subprocess.run([str(fmpy_cli), "validate", str(path)], capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0 and "No problems found" in proc.stdout, proc.stdout + proc.stderr


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    exe = tmp_path_factory.mktemp("host") / "fmi2_host"
    subprocess.run([find_compiler(), "-O2", "-std=c99", f"-I{fmi_headers()}", str(FMUS_DIR / "testhost" / "fmi2_host.c"),
                    "-o", str(exe), "-ldl", "-lm"], check=True, capture_output=True, text=True)
    return exe


#: inputs driven as a + b sin(w t) in the host comparisons: (input name, a, b, w)
WAVES = (("l", 8.0, 0.5, 2.0), ("dq[0]", 0.0, 0.2, 3.0))


def kernel_rk4(block, n: int, waves=(), held: bool = False) -> np.ndarray:
    """Reference: the block's own kernel (Python) integrated by RK4 at H from the FMU's start
    values, the inputs ``waves`` evaluated at each stage time (``held``: at the step's start)."""
    import math

    from quadform.fmu.export import _initial_point

    sc, _ = native_block()
    x, u = _initial_point(sc, "f1.ctrl")
    flat = np.concatenate([np.ravel(v) for v in u])
    names = [q.name if q.shape == () else f"{q.name}[{i}]" for q in block.inputs for i in range(q.size)]
    k = block.kernel()

    def f(t, x, tu):
        v = flat.copy()
        for name, a, b, w in waves:
            v[names.index(name)] = a + b * math.sin(w * tu)
        args, i = [], 0
        for q in block.inputs:
            args.append(float(v[i]) if q.shape == () else v[i:i + q.size].copy())
            i += q.size
        ys = [np.empty(q.size) for q in block.outputs]
        dx = np.empty(x.size)
        assert k.output(t, x, *args, k.params, *ys, dx) == 0
        return np.concatenate(ys), dx

    rows = []
    for i in range(n + 1):
        t = i * H
        y, k1 = f(t, x, t)
        rows.append(y)
        if i == n:
            break
        _, k2 = f(t + H / 2, x + H / 2 * k1, t if held else t + H / 2)
        _, k3 = f(t + H / 2, x + H / 2 * k2, t if held else t + H / 2)
        _, k4 = f(t + H, x + H * k3, t if held else t + H)
        x = x + (H / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
    return np.array(rows)


@pytest.mark.parametrize("kind", ["me", "cs"])
def test_c_host_runs_it(ctrl2, host, kind, tmp_path):
    from fmpy import read_model_description

    md = read_model_description(str(ctrl2))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [v for v in md.modelVariables if v.causality == "output"]
    n = 300
    waves = [f"{vr[name]}~{a!r}:{b!r}:{w!r}" for name, a, b, w in WAVES]
    proc = subprocess.run([str(host), str(extracted(ctrl2, tmp_path)), md.guid, kind, repr(H), str(n), "38",
                           ",".join(str(v.valueReference) for v in outs), *waves],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    rows = np.array([[float(x) for x in line.split()] for line in proc.stdout.splitlines()])
    assert rows.shape == (n + 1, 1 + len(outs))
    _, block = native_block()
    # ME: the host's RK4 with the inputs at the stage times; CS: RK4 inside doStep, inputs held
    ref = kernel_rk4(block, n, WAVES, held=kind == "cs")
    np.testing.assert_allclose(rows[:, 1:], ref, rtol=0, atol=1e-9)
    assert np.ptp(rows[:, 1]) > 1e-2 and np.ptp(rows[:, 2]) > 1e-3  # F and tau moved: a real comparison


def test_ecospy_runs_it(ctrl2):
    try:
        from ecospy import EcosSimulation, EcosSimulationStructure
    except Exception as e:  # not installed, or libtbb12 missing
        pytest.skip(f"ecospy not importable ({type(e).__name__}: {e}); "
                    "install with `apt-get install -y libtbb12 && pip install ecospy`")
    n = 300
    ss = EcosSimulationStructure()
    ss.add_model("ctrl", str(ctrl2))
    sim = EcosSimulation(structure=ss, step_size=H)
    sim.init()
    sim.step(n)
    got = [sim.get_real("ctrl::F"), sim.get_real("ctrl::tau[0]"), sim.get_real("ctrl::tau[2]")]
    t = sim.get_time()
    sim.terminate()
    sim.free()
    assert t == pytest.approx(n * H, abs=1e-9)
    _, block = native_block()
    ref = kernel_rk4(block, n)[-1]
    np.testing.assert_allclose(got, [ref[0], ref[1], ref[3]], rtol=0, atol=1e-9)


# -- closed around the native plant: Section IV-A -------------------------------------------------
def layer(tmp: Path) -> Path:
    """paper_iv_a with the follower's shared parameters no longer routed into ctrl (an fmu block
    takes none); f2's controller gets them directly."""
    text = (f"extends: {SCENARIOS / 'paper_iv_a.yaml'}\nsubsystems:\n  follower:\n    params:\n"
            + "".join(f"      {k}: {{$delete: [ctrl.{k}]}}\n" for k in KEYS)
            + "blocks:\n  f1: {params: {ctrl.psi_d: {$delete: true}}}\n"
            + "  f2: {params: {ctrl.l_d: 6, ctrl.alpha_d: -pi/3, ctrl.beta_d: -pi/3, ctrl.r_a: 2, ctrl.r_c: 15}}\n")
    path = tmp / "iv_a_ctrl_fmu.yaml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def native_run():
    from quadform.scenario import run

    return run("paper_iv_a")


def fmu_run(fmu: Path, kind: str, tmp: Path, fmi: int = 2):
    from quadform.fmu.export import port_map
    from quadform.scenario import run

    _, block = native_block()
    spec = {"type": "fmu", "params": {"path": str(fmu), "kind": kind, "port_map": port_map(block, fmi)}}
    return run(str(layer(tmp)), ["f1.ctrl=" + json.dumps(spec)])


@pytest.mark.parametrize("fmi", [2, 3])
def test_model_exchange_reproduces_section_iv_a(native_run, ctrl2, ctrl3, fmi, tmp_path):
    r = fmu_run(ctrl2 if fmi == 2 else ctrl3, "me", tmp_path, fmi)
    assert r.meta["engine"] == "compiled" and r.t[-1] == pytest.approx(20.0)
    for path in ("f1.plant.p", "f1.plant.q", "f1.ctrl.F", "f1.ctrl.tau", "f1.ctrl.e1", "f2.plant.p"):
        np.testing.assert_allclose(r[path], native_run[path], rtol=0, atol=1e-9, err_msg=path)
    for f in ("R1", "R2"):  # Table 1's figure and the safety verdict
        got, want = r.summary["followers"][f], native_run.summary["followers"][f]
        assert got["safe"] and got["rms_e1_ss"] == pytest.approx(want["rms_e1_ss"], rel=1e-9, abs=1e-12)


def test_co_simulation_closes_the_loop(native_run, ctrl2, tmp_path):
    r = fmu_run(ctrl2, "cs", tmp_path)
    d = np.max(np.abs(r["f1.plant.p"] - native_run["f1.plant.p"]))
    # the controller's outputs held over each 1 ms step: a first-order difference, not a failure
    assert 1e-6 < d < 0.5
    assert np.max(np.abs(r["f1.plant.p"][-1] - native_run["f1.plant.p"][-1])) < 0.05


# -- a kernel that cannot produce a value ----------------------------------------------------------
def test_kernel_status_is_an_fmi_error(ctrl2, tmp_path, capfd, caplog):
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Model

    md = read_model_description(str(ctrl2))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Model(guid=md.guid, unzipDirectory=extract(str(ctrl2), str(tmp_path / "x")), modelIdentifier="ctrl",
                    instanceName="c")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr["l"]], [1.0])  # below r_a = 2 m: outside the controller's domain
    with pytest.raises(FMICallException):
        fmu.exitInitializationMode()
    fmu.freeInstance()
    # fmpy prints the FMU's log messages, or quadform's FMU host (once imported) logs them
    logged = capfd.readouterr().out + caplog.text
    assert "block 'f1.ctrl' (proposed): the kernel returned status 1" in logged, logged


# -- what cannot be exported -----------------------------------------------------------------------
PY_ONLY = '''
from quadform import Block, Param

class PyGain(Block):
    """A user's block without a kernel."""
    type_name = "py_gain"
    params = (Param("k", "float", 2.0, "gain", unit="1"),)

    def setup(self, p):
        self.add_input("u", (), "1")
        self.add_output("y", (), "1")

    def output(self, t, x, u, p):
        return (p.k * u[0],)
'''


def test_python_only_block_is_refused(tmp_path):
    (tmp_path / "pyonly_mod.py").write_text(PY_ONLY)
    (tmp_path / "s.yaml").write_text("name: s\ntime: {stop: 1, step: 0.01}\nblocks:\n"
                                     "  src: {type: constant, params: {value: 1.0}}\n"
                                     "  g: {type: 'pyonly_mod:PyGain'}\nconnections:\n  - src.y -> g.u\n")
    import os

    env = {"PYTHONPATH": f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    proc = quadform(["fmu", "export", tmp_path / "s.yaml", "--block", "g", "-o", tmp_path / "g.fmu"], env=env)
    assert proc.returncode == 2
    line = one_error_line(proc)
    assert "block 'g'" in line and "no kernel" in line and "Python" in line
    assert not (tmp_path / "g.fmu").exists()


@pytest.mark.parametrize("args, expected", [
    (["paper_iv_a_fmu", "--block", "f1.plant"], "block 'f1.plant' (fmu) is an FMU already"),
    (["paper_iv_a", "--block", "f1.nope"], "no block 'f1.nope'"),
    (["paper_iv_a", "--block", "f1.ctrl", "--cs-step", "0"], "--cs-step 0.0: expected a step > 0 s"),
])
def test_refused_with_one_line(args, expected, tmp_path):
    proc = quadform(["fmu", "export", *args, "-o", tmp_path / "x.fmu"])
    assert proc.returncode == 2
    assert expected in one_error_line(proc)
    assert not (tmp_path / "x.fmu").exists()


def test_output_must_be_a_file_name(tmp_path):
    proc = quadform(["fmu", "export", "paper_iv_a", "--block", "f1.ctrl", "-o", tmp_path])
    assert proc.returncode == 2 and "is a folder" in one_error_line(proc)
    proc = quadform(["fmu", "export", "paper_iv_a", "--block", "f1.ctrl", "-o", tmp_path / "x.zip"])
    assert proc.returncode == 2 and "ending in .fmu" in one_error_line(proc)


@pytest.fixture
def small_fs(tmp_path):
    """A 12 KiB tmpfs: room for the output check, not for the FMU (unmounted afterwards)."""
    where = tmp_path / "small"
    where.mkdir()
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=12k", "tmpfs", str(where)], capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({proc.stderr.strip() or 'mount failed'})")
    yield where
    subprocess.run(["umount", str(where)], check=True)


def test_disk_full_while_writing_is_exit_1(small_fs):
    proc = quadform(["fmu", "export", "hover_pd", "--block", "ctrl", "-o", small_fs / "ctrl.fmu"], timeout=600)
    assert proc.returncode == 1
    line = one_error_line(proc)
    assert f"cannot write {small_fs / 'ctrl.fmu'}" in line and "No space left" in line
    assert list(small_fs.iterdir()) == []  # no partial file left behind


def test_allocating_kernel_rbsmc_reproduces_its_run_bit_for_bit(tmp_path):
    """The RB-SMC kernel allocates arrays (numba's NRT, answered by native_rt.c): exported, closed
    around the native plant in Model Exchange, the run is the native one to the last bit."""
    from quadform.fmu.export import port_map, undefined_symbols
    from quadform.scenario import load_scenario, run

    fmu = tmp_path / "rbsmc.fmu"
    proc = quadform(["fmu", "export", "paper_iv_a_rbsmc", "--block", "f1.ctrl", "-o", fmu], timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(tmp_path / "x")
    lib = next((tmp_path / "x" / "binaries").rglob("rbsmc.*"))
    if shutil.which("nm"):
        assert not [s for s in undefined_symbols(lib) if s.startswith(("Py", "numba_", "NRT_"))]
    base = SCENARIOS / "paper_iv_a_rbsmc.yaml"
    native = load_scenario(base, ["time.stop=5"])
    lay = tmp_path / "layer.yaml"
    lay.write_text(f"extends: {base}\nsubsystems:\n  follower_rbsmc:\n    params:\n"
                   + "".join(f"      {k}: {{$delete: [ctrl.{k}]}}\n" for k in ("l_d", "alpha_d", "beta_d"))
                   + "blocks:\n  f2: {params: {ctrl.l_d: 6, ctrl.alpha_d: -pi/3, ctrl.beta_d: -pi/3}}\n")
    spec = {"type": "fmu", "params": {"path": str(fmu), "kind": "me", "port_map": port_map(dict(native.built.blocks)["f1.ctrl"])}}
    a = run(native)
    b = run(str(lay), ["time.stop=5", "f1.ctrl=" + json.dumps(spec)])
    for path in ("f1.plant.p", "f1.plant.q", "f1.ctrl.F", "f1.ctrl.tau"):
        assert np.array_equal(a[path], b[path]), path
    assert np.ptp(a["f1.ctrl.F"]) > 1.0

"""``quadform fmu export --block SUB`` / ``--block .``: a subsystem or the whole scenario as one native FMU.

The follower subsystem f1 of paper_iv_a (sensor, proposed controller, saturation, plant,
disturbances) is exported as one Model Exchange FMU and closed with the native rest of IV-A (f1
replaced by an ``fmu`` block in a scenario layer): it reproduces the native run (1e-9). The whole
scenario, exported with ``--block .`` (no inputs, every block output an FMU output), is run by
quadform's ``fmu`` block (1e-9) and by fmpy's own solvers. Runs are 3 s (the exports are module
fixtures: 10-25 s each).
"""
from __future__ import annotations

import json
import os
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from tests.support.cli import one_error_line, quadform
from tests.support.paths import SCENARIOS

STOP = 3.0
FOLLOWER_INPUTS = {"p_leader": 3, "v_leader": 3, "a_leader": 3, "psi_leader": 1, "dpsi_leader": 1, "ddpsi_leader": 1}
FOLLOWER_OUTPUTS = {"p": 3, "q": 3, "e1": 3}


def export(out: Path, *args: str) -> Path:
    proc = quadform(["fmu", "export", *args, "-o", out], timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.strip() == str(out)
    return out


@pytest.fixture(scope="module")
def f1(tmp_path_factory) -> Path:
    return export(tmp_path_factory.mktemp("sub") / "f1.fmu", "paper_iv_a", "--block", "f1", "--kind", "me")


@pytest.fixture(scope="module")
def whole(tmp_path_factory) -> Path:
    return export(tmp_path_factory.mktemp("whole") / "iva.fmu", "paper_iv_a", "--block", ".")


@pytest.fixture(scope="module")
def native():
    from quadform.scenario import run

    return run("paper_iv_a", [f"time.stop={STOP}"])


def names(port: str, n: int) -> str | list[str]:
    return port if n == 1 else [f"{port}[{i}]" for i in range(n)]


# -- the variables ------------------------------------------------------------------------------
def test_subsystem_variables(f1):
    from fmpy import read_model_description

    from quadform.scenario import load_scenario

    md = read_model_description(str(f1))
    v = {x.name: x for x in md.modelVariables}
    ins = [x.name for x in md.modelVariables if x.causality == "input"]
    outs = [x.name for x in md.modelVariables if x.causality == "output"]
    assert ins == [n for p, k in FOLLOWER_INPUTS.items() for n in np.atleast_1d(names(p, k))]
    assert outs == [n for p, k in FOLLOWER_OUTPUTS.items() for n in np.atleast_1d(names(p, k))]
    assert v["p[0]"].unit == "m" and v["v_leader[2]"].unit == "m/s"
    blocks = dict(load_scenario("paper_iv_a").built.blocks)
    assert md.numberOfContinuousStates == blocks["f1.plant"].n_states + blocks["f1.ctrl"].n_states == 50
    assert v["der(ctrl.eta_bar1_1)"].derivative is v["ctrl.eta_bar1_1"]
    assert float(v["x0.ctrl.eta_bar1_1"].start) != 0.0  # after the scenario's initialisation
    assert float(v["x0.plant.x"].start) == 15.0 and float(v["x0.plant.y"].start) == 5.0  # plant.p0 of f1
    assert v["ctrl.k1_bar"].causality == "parameter" and float(v["ctrl.k1_bar"].start) == blocks["f1.ctrl"].p.k1_bar
    assert v["ctrl.k1_bar"].unit == "1/s" and v["sensor.r_a"].unit == "m" and float(v["sensor.r_a"].start) == 2.0
    # a plain-tuple kernel's params: named by the block's Param of the same value where only one has it
    assert v["plant.m"].unit == "kg" and float(v["plant.m"].start) == 4.34 and "matched by value" in v["plant.m"].description
    assert "sensor.P1" in v and "sensor.alpha_d" not in v  # alpha_d = beta_d = pi/3: ambiguous
    assert md.modelExchange is not None and md.coSimulation is None  # --kind me
    # direct feedthrough traced through the inner blocks: the plant's p is a state, the sensor's e1 sees p_leader
    deps = {o.variable.name: {d.name for d in (o.dependencies or [])} for o in md.outputs}
    assert not any(d in deps["p[0]"] for d in ins)
    assert "p_leader[0]" in deps["e1[0]"] and "a_leader[0]" not in deps["e1[0]"]


@pytest.mark.skipif(shutil.which("nm") is None, reason="nm (binutils) is not installed")
def test_library_has_no_python_symbols(f1, tmp_path):
    import fmpy

    from quadform.fmu.export import undefined_symbols

    with zipfile.ZipFile(f1) as zf:
        zf.extractall(tmp_path)
    undefined = undefined_symbols(tmp_path / "binaries" / fmpy.platform / f"f1{fmpy.sharedLibraryExtension}")
    assert {"sin", "cos"} & {s.split("@")[0] for s in undefined}
    assert [s for s in undefined if s.startswith(("Py", "_Py", "numba_", "NRT_"))] == []


@pytest.mark.parametrize("which", ["f1", "whole"])
def test_fmpy_validate(f1, whole, which):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(f1 if which == "f1" else whole)) == []


def test_fmi3_subsystem_validates(tmp_path):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    fmu = export(tmp_path / "f1_3.fmu", "paper_iv_a", "--block", "f1", "--fmi", "3")
    assert validate_fmu(str(fmu)) == []
    v = {x.name: x for x in read_model_description(str(fmu)).modelVariables}
    assert [int(d.start) for d in v["p_leader"].dimensions] == [3] and v["e1"].causality == "output"


# -- closed with the native rest of IV-A ----------------------------------------------------------
def test_f1_closed_with_native_rest_reproduces_iv_a(f1, native, tmp_path):
    from quadform.scenario import run

    port_map = {"inputs": {p: names(p, k) for p, k in FOLLOWER_INPUTS.items()},
                "outputs": {p: names(p, k) for p, k in FOLLOWER_OUTPUTS.items()}}
    spec = {"type": "fmu", "params": {"path": str(f1), "kind": "me", "port_map": port_map}}
    layer = tmp_path / "iv_a_f1_fmu.yaml"  # f1 is one fmu block now: only R2 keeps its formation metrics
    layer.write_text(f"extends: {SCENARIOS / 'paper_iv_a.yaml'}\nblocks:\n  f1: {{$replace: {json.dumps(spec)}}}\n"
                     "formation:\n  - {name: R2, leader: leader, plant: f2.plant, sensor: f2.sensor, "
                     "controller: f2.ctrl, saturation: f2.sat}\n")
    r = run(str(layer), [f"time.stop={STOP}"])
    assert r.meta["engine"] == "compiled" and r.t[-1] == pytest.approx(STOP)
    for got, want in (("f1.p", "f1.plant.p"), ("f1.q", "f1.plant.q"), ("f1.e1", "f1.sensor.e1"), ("f2.plant.p", "f2.plant.p")):
        assert np.ptp(native[want]) > 0.1  # the signal moves: not a trivial match
        np.testing.assert_allclose(r[got], native[want], rtol=0, atol=1e-9, err_msg=got)


# -- the whole scenario ----------------------------------------------------------------------------
SIGNALS = {"f1_p": ("f1.plant.p", 3), "f1_tau": ("f1.ctrl.tau", 3), "f1_e1": ("f1.sensor.e1", 3),
           "f2_q": ("f2.plant.q", 3), "f2_F": ("f2.ctrl.F", 1), "lead_p": ("leader.p", 3)}


def test_whole_scenario_has_no_inputs(whole):
    from fmpy import read_model_description

    md = read_model_description(str(whole))
    assert not [x for x in md.modelVariables if x.causality == "input"]
    outs = {x.name for x in md.modelVariables if x.causality == "output"}
    assert {"leader.p[0]", "f1.ctrl.F", "f2.sat.u", "f2.plant.q[2]"} <= outs
    assert md.numberOfContinuousStates == 100  # two followers: 2 x (12 plant + 38 controller)


def test_whole_scenario_in_an_fmu_block_reproduces_iv_a(whole, native, tmp_path):
    from quadform.scenario import run

    outputs = {port: names(sig, n) for port, (sig, n) in SIGNALS.items()}
    spec = {"type": "fmu", "params": {"path": str(whole), "kind": "me", "port_map": {"outputs": outputs}}}
    sc = tmp_path / "whole.yaml"
    sc.write_text(f"name: whole\ntime: {{stop: {STOP}, step: 0.001}}\nsolver: {{method: rk4}}\n"
                  f"blocks:\n  sys: {json.dumps(spec)}\nlog: {{every: 0.01}}\n")
    r = run(str(sc))
    assert r.meta["engine"] == "compiled" and len(r.t) == len(native.t)
    for port, (sig, _) in SIGNALS.items():
        np.testing.assert_allclose(r[f"sys.{port}"].reshape(native[sig].shape), native[sig], rtol=0, atol=1e-9,
                                   err_msg=sig)


def test_fmpy_runs_the_whole_scenario(whole, native):
    """fmpy's Co-Simulation (the FMU's own RK4 at cs_step = time.step) gives the native run (1e-9);
    its Model Exchange solver (CVode, rtol 1e-10) differs from RK4 at 1 ms by no more than twice
    what halving the native step changes (RK4's own error here: the saturation is not smooth)."""
    from fmpy import simulate_fmu

    from quadform.scenario import run

    outs = [f"f1.plant.p[{i}]" for i in range(3)]
    want = native["f1.plant.p"]
    cs = simulate_fmu(str(whole), fmi_type="CoSimulation", stop_time=STOP, output_interval=0.01, output=outs)
    got = np.column_stack([cs[n] for n in outs])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    me = simulate_fmu(str(whole), fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-10,
                      stop_time=STOP, output_interval=0.01, output=outs)
    d_me = np.max(np.abs(np.column_stack([me[n] for n in outs]) - want))
    half = run("paper_iv_a", [f"time.stop={STOP}", "time.step=0.0005"])
    d_half = np.max(np.abs(half["f1.plant.p"] - want))
    assert 0 < d_me <= 2 * d_half and d_half < 1e-3


# -- what cannot be exported ----------------------------------------------------------------------
PY_ONLY = '''
from quadform import Block, Param

class PyGain(Block):
    """A user's block without a kernel."""
    type_name = "py_gain"
    params = (Param("k", "float", 2.0, "gain", unit="1"),)

    def setup(self, p):
        self.add_input("F", (), "N")
        self.add_output("u", (), "N")

    def output(self, t, x, u, p):
        return (p.k * u[0],)
'''


def small(tmp: Path, inner: str) -> Path:
    path = tmp / "s.yaml"
    path.write_text("name: s\ntime: {stop: 1, step: 0.01}\nsubsystems:\n  chain:\n    inputs: {u: g.F}\n"
                    f"    outputs: {{y: g.u}}\n    blocks:\n      g: {inner}\nblocks:\n"
                    "  src: {type: constant, params: {value: 1.0, unit: N}}\n  c: {type: chain}\nconnections:\n  - src.y -> c.u\n")
    return path


@pytest.mark.parametrize("block", ["c", "."])
def test_python_only_inner_block_is_refused(block, tmp_path):
    (tmp_path / "pyonly_mod.py").write_text(PY_ONLY)
    env = {"PYTHONPATH": f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    s = small(tmp_path, "{type: 'pyonly_mod:PyGain'}")
    proc = quadform(["fmu", "export", s, "--block", block, "-o", tmp_path / "c.fmu"], env=env)
    assert proc.returncode == 2
    line = one_error_line(proc)
    assert "block 'c.g'" in line and "no kernel" in line
    assert ("subsystem 'c'" if block == "c" else "the whole scenario") in line
    assert not (tmp_path / "c.fmu").exists()


def test_sampled_inner_block_is_refused(tmp_path):
    s = small(tmp_path, "{type: thrust_saturation, params: {F_min: 0, F_max: 10}, sample_time: 0.1}")
    proc = quadform(["fmu", "export", s, "--block", "c", "-o", tmp_path / "c.fmu"])
    assert proc.returncode == 2
    line = one_error_line(proc)
    assert "block 'c.g'" in line and "sampled" in line


@pytest.mark.parametrize("args, expected", [
    (["paper_iv_a_fmu", "--block", "f1"], "subsystem 'f1': block 'f1.plant' (fmu) is an FMU already"),
    (["paper_iv_a", "--block", "f3"], "no block 'f3' (nor a subsystem)"),
])
def test_refused_with_one_line(args, expected, tmp_path):
    proc = quadform(["fmu", "export", *args, "-o", tmp_path / "x.fmu"])
    assert proc.returncode == 2
    line = one_error_line(proc)
    assert expected in line
    if "f3" in args:
        assert "subsystems: f1, f2" in line
    assert not (tmp_path / "x.fmu").exists()


def test_stateless_subsystem_in_fmpy(tmp_path):
    """A subsystem without states (a saturation to [0, 10] N) exported and run by fmpy: y = min(u, 10)."""
    from fmpy import simulate_fmu

    s = small(tmp_path, "{type: thrust_saturation, params: {F_min: 0, F_max: 10}}")
    fmu = export(tmp_path / "c.fmu", str(s), "--block", "c")
    r = simulate_fmu(str(fmu), fmi_type="CoSimulation", stop_time=0.1, output_interval=0.05,
                     start_values={"u": 12.5}, output=["y"])
    assert list(r["y"]) == [10.0, 10.0, 10.0]


NESTED = """name: s
time: {stop: 1, step: 0.01}
subsystems:
  inner:
    inputs: {u: g.F}
    outputs: {y: g.u}
    blocks:
      g: {type: thrust_saturation, params: {F_min: 0, F_max: 10}}
  chain:
    inputs: {u: a.u}
    outputs: {y: a.y}
    blocks:
      a: {type: inner}
      h: {type: thrust_saturation, params: {F_min: 0, F_max: 5}}
blocks:
  src: {type: constant, params: {value: 1.0, unit: N}}
  c: {type: chain}
connections:
  - src.y -> c.u, c.h.F
"""


def test_nested_subsystem_and_a_wire_that_bypasses_the_inputs(tmp_path):
    from fmpy import read_model_description

    s = tmp_path / "nested.yaml"
    s.write_text(NESTED)
    fmu = export(tmp_path / "ca.fmu", str(s), "--block", "c.a")  # a subsystem inside a subsystem
    md = read_model_description(str(fmu))
    assert [(x.name, x.causality) for x in md.modelVariables if x.causality in ("input", "output")] == [
        ("u", "input"), ("y", "output")]
    # c.h.F is wired from outside c without being one of c's inputs: the FMU could not take it
    proc = quadform(["fmu", "export", s, "--block", "c", "-o", tmp_path / "c.fmu"])
    assert proc.returncode == 2
    assert "subsystem 'c': input c.h.F is driven by src.y from outside" in one_error_line(proc)
    assert not (tmp_path / "c.fmu").exists()


def test_inner_kernel_status_is_an_fmi_error_naming_the_block(f1, tmp_path, capfd, caplog):
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Model

    md = read_model_description(str(f1))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Model(guid=md.guid, unzipDirectory=extract(str(f1), str(tmp_path / "x")), modelIdentifier="f1",
                    instanceName="f1")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr[f"p_leader[{i}]"] for i in range(3)], [15.5, 5.0, 0.0])  # 0.5 m from the follower: r < r_a
    with pytest.raises(FMICallException):
        fmu.exitInitializationMode()
    fmu.freeInstance()
    logged = capfd.readouterr().out + caplog.text
    assert "subsystem 'f1': block 'f1.sensor' (formation_sensor): its kernel returned status 1" in logged, logged

"""Section IV-A as an SSP of native FMUs (issue 15): every block exported, run by quadform and fmpy.

``quadform ssp from-scenario`` exports each block of IV-A (``fmu export``) and writes
the all-FMU scenario, ``quadform ssp export`` the archive. To keep the exports to seven (leader,
sensor, controller, saturation, plant, two disturbances; about 20 s) and the runs short, the
scenario is ``data/iv_a_one.yaml``: IV-A without f2, 3 s (f2 is the same blocks with other
parameters; the README quotes the full 20 s two-follower run).

- Model Exchange: the engine's RK4 integrates all FMU states together, as in the native run, so
  the trajectories agree to rounding (measured 5e-14 m, 6e-12 N: ``np.dot``'s BLAS summation
  against the C loop, as for the single controller in tests/fmu/test_fmu_export.py); 1e-9.
- Co-Simulation: fmpy's ``simulate_ssp`` couples by Jacobi (every component's outputs are those
  of the previous step, feedthrough included: the loop plant -> sensor -> controller ->
  saturation -> plant gains a step per block), quadform evaluates a feedthrough output at the
  communication point. Both are first order in the step: they differ by 0.14 m at 1 ms and the
  difference halves with the step (measured ratio 2.1), which the test checks, together with the
  components without inputs (leader, disturbances), which agree to 7e-13 (fmpy's clock is
  ``t += h``). fmpy as published cannot start IV-A: it sets every connector to 0.0 before the
  first step, which puts the follower on the leader, outside the sensor's domain; the comparison
  changes that one thing (inputs start at their FMUs' start values, the scenario's t0 inputs).
"""
from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.ssp.ssd import read_ssd
from lxml import etree

import quadform
from quadform.scenario import load_scenario
from quadform.ssp import export_ssp, load
from quadform.ssp.from_scenario import fmu_scenario
from tests.support.cli import one_error_line
from tests.support.cli import quadform as cli
from tests.support.paths import ROOT

from .conftest import DATA

SCENARIO = DATA / "iv_a_one.yaml"
SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
STOP, H = 3.0, 1e-3
N = round(STOP / H)
BLOCKS = {"leader", "f1_plant", "f1_sensor", "f1_ctrl", "f1_sat", "f1_d", "f1_tau_d"}


def tool(scenario, out, env: dict | None = None) -> subprocess.CompletedProcess:
    """``quadform ssp from-scenario SCENARIO -o OUT`` in a subprocess."""
    return subprocess.run([sys.executable, "-m", "quadform.cli", "ssp", "from-scenario", str(scenario), "-o", str(out)],
                          capture_output=True, text=True, timeout=900, cwd=ROOT, env={**os.environ, **(env or {})})


@pytest.fixture(scope="module")
def archives(tmp_path_factory) -> dict[str, object]:
    """The FMUs (exported once, through the command line), the ME and CS archives."""
    d = tmp_path_factory.mktemp("iv_a_fmus")
    proc = tool(SCENARIO, d)
    assert proc.returncode == 0, proc.stderr[-3000:]
    scenario = d / "iv_a_one_fmus.yaml"
    assert proc.stdout.strip() == str(scenario)
    me = d / "iv_a.ssp"
    proc = cli(["ssp", "export", scenario, "-o", me])
    assert proc.returncode == 0 and proc.stdout.strip() == str(me), proc.stderr[-3000:]
    cs_scenario = fmu_scenario(load_scenario(SCENARIO), d, kind="cs", reuse=True)
    return {"dir": d, "me": me, "cs": export_ssp(cs_scenario, d / "iv_a_cs.ssp")}


@pytest.fixture(scope="module")
def native():
    return quadform.run(str(SCENARIO), ["log.every=0.001"])


def test_every_block_is_an_fmu_wired_like_the_original(archives):
    sc = load_scenario(SCENARIO)
    ssd = read_ssd(str(archives["me"]))  # fmpy's reader (it validates the SSD)
    elements = {e.name: e for e in ssd.system.elements}
    assert set(elements) == BLOCKS == {p.replace(".", "_") for p, _ in sc.built.blocks}
    for kind, implementation in (("me", "ModelExchange"), ("cs", "CoSimulation")):
        with zipfile.ZipFile(archives[kind]) as z:
            root = etree.fromstring(z.read("SystemStructure.ssd"))
        assert {c.get("implementation") for c in root.iter(f"{{{SSD_NS}}}Component")} == {implementation}
    blocks = dict(sc.built.blocks)

    def size(ref: str) -> int:
        b, _, port = ref.rpartition(".")
        return next(q.size for q in blocks[b].inputs if q.name == port)

    assert len(ssd.system.connections) == sum(size(dst) for dst in sc.built.drivers) > 40


def test_quadform_runs_the_me_archive_as_the_native_run(archives, native, tmp_path):
    proc = cli(["run", archives["me"], "--quiet", "--summary", tmp_path / "s.json"], timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    r = quadform.run(load(archives["me"], ["log.every=0.001"]))
    assert r.meta["engine"] == "compiled" and r.t.size == N + 1 and r.t[-1] == pytest.approx(STOP)
    for ours, theirs in (("f1_plant.p", "f1.plant.p"), ("f1_plant.q", "f1.plant.q"), ("f1_ctrl.F", "f1.ctrl.F"),
                         ("f1_sat.u", "f1.sat.u"), ("f1_ctrl.tau", "f1.ctrl.tau"), ("f1_sensor.e1", "f1.sensor.e1")):
        np.testing.assert_allclose(r[ours], native[theirs], rtol=0, atol=1e-9, err_msg=ours)
    assert np.ptp(native["f1.plant.p"][:, 0]) > 1.0  # the follower moves: not a trivial agreement


def test_plain_simulate_ssp_stops_at_the_sensor(archives, capfd, caplog):
    """fmpy starts every connector at 0.0: the follower sits on the leader, outside the sensor's domain."""
    from fmpy.fmi1 import FMICallException
    from fmpy.ssp.simulation import simulate_ssp

    with pytest.raises(FMICallException, match="fmi2DoStep"):
        simulate_ssp(str(archives["cs"]), stop_time=STOP, step_size=H)
    logged = capfd.readouterr().out + caplog.text  # fmpy's print, or quadform's FMU logger once installed
    assert "block 'f1.sensor'" in logged and "status 1" in logged and "t = 0" in logged


def fmpy_run(ssp, h: float, monkeypatch) -> np.ndarray:
    """simulate_ssp with each input connector starting at its FMU's start value (the scenario's
    input at t0) instead of 0.0 -- the one change to fmpy's host."""
    import fmpy.ssp.simulation as fs

    plain = fs.instantiate_fmu

    def instantiate(component, *args, **kwargs):
        plain(component, *args, **kwargs)
        for c in component.connectors:
            if c.kind == "input":
                c.value = fs.get_value(component, c.name)

    monkeypatch.setattr(fs, "instantiate_fmu", instantiate)
    return fs.simulate_ssp(str(ssp), stop_time=STOP, step_size=h)


def test_fmpy_simulate_ssp_and_quadform_cs_converge_together(archives, native, monkeypatch):
    diffs = {}
    for h in (1e-3, 5e-4):
        m = round(H / h)
        r = fmpy_run(archives["cs"], h, monkeypatch)
        q = quadform.run(load(archives["cs"], ["log.every=0.001", f"time.step={h}"]))
        assert q.t.size == N + 1
        rows = slice(m - 1, m * N, m)  # fmpy's row k: after the step from t_k (quadform: row k + 1)
        fm = np.stack([r[f"f1_plant.p[{i}]"][rows] for i in range(3)], axis=1)
        assert fm.shape == (N, 3)
        for name in ("leader.p[2]", "leader.a[0]", "f1_d.w[2]", "f1_tau_d.w[0]"):  # no inputs: the same FMU calls
            port, _, i = name.partition("[")  # fmpy's time is t += h: 2e-13 off k h after 3 s, 7e-13 here
            np.testing.assert_allclose(r[name][rows], q[port][1:, int(i[:-1])], rtol=0, atol=5e-12, err_msg=name)
        diffs[h] = np.max(np.abs(fm - q["f1_plant.p"][1:]))
        native_gap = np.max(np.abs(q["f1_plant.p"] - native["f1.plant.p"]))
        assert native_gap < 0.2 and np.max(np.abs(fm - native["f1.plant.p"][1:])) < 0.35
    assert 1e-3 < diffs[1e-3] < 0.2
    assert 1.8 < diffs[1e-3] / diffs[5e-4] < 2.4  # first order in the step: the same limit


def test_a_block_without_kernel_is_refused(tmp_path):
    """Nothing is left out silently: a Python-only block is one error naming it, exit 2."""
    from tests.fmu.test_fmu_export import PY_ONLY

    (tmp_path / "pyonly_mod.py").write_text(PY_ONLY)
    (tmp_path / "s.yaml").write_text("name: s\ntime: {stop: 1, step: 0.01}\nblocks:\n"
                                     "  src: {type: constant, params: {value: 1.0}}\n"
                                     "  g: {type: 'pyonly_mod:PyGain'}\nconnections:\n  - src.y -> g.u\n")
    proc = tool(tmp_path / "s.yaml", tmp_path / "out", {"PYTHONPATH": f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"})
    assert proc.returncode == 2
    line = one_error_line(proc)
    assert "block 'g'" in line and "no kernel" in line
    assert not (tmp_path / "out").exists()


def test_an_fmu_block_is_kept_as_it_is(tmp_path):
    """The project's airframe FMU (as in paper_iv_a_fmu) is copied with its port_map and
    parameters; the thrust source beside it is exported."""
    (tmp_path / "s.yaml").write_text(
        "name: climb\ntime: {stop: 1, step: 0.001}\nsolver: {method: rk4}\nblocks:\n"
        "  thrust: {type: constant, params: {value: 50.0, unit: N}}\n"
        "  plant: {type: fmu, params: {path: '@quadrotor_fmi2.fmu', kind: me, parameters: {m: 4.34, z0: 1.5},\n"
        "          port_map: {inputs: {u: F}, outputs: {p: [x, y, z]}}}}\n"
        "connections:\n  - thrust.y -> plant.u\n")
    proc = tool(tmp_path / "s.yaml", tmp_path / "out")
    assert proc.returncode == 0, proc.stderr[-3000:]
    ssp = export_ssp(Path(proc.stdout.strip()), tmp_path / "climb.ssp")
    with zipfile.ZipFile(ssp) as z:
        assert {"resources/thrust.fmu", "resources/plant.fmu"} <= set(z.namelist())
        assert b'name="plant.z0"' in z.read("resources/parameters.ssv")
    got, want = quadform.run(ssp), quadform.run(str(tmp_path / "s.yaml"))
    assert want["plant.p"][-1, 2] - 1.5 > 0.5  # it climbs: (50 / 4.34 - 9.8) / 2 = 0.86 m in 1 s
    np.testing.assert_allclose(got["plant.p"], want["plant.p"], rtol=0, atol=1e-12)


def test_bad_input_is_one_error_line(tmp_path):
    proc = tool(tmp_path / "missing.yaml", tmp_path / "out")
    assert proc.returncode == 2 and "missing.yaml" in one_error_line(proc)
    (tmp_path / "file").write_text("")
    proc = tool(SCENARIO, tmp_path / "file" / "out")  # the output folder's parent is a file
    assert proc.returncode == 1 and "cannot write" in one_error_line(proc) and "out" in proc.stderr

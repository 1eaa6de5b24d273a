"""The C FMUs of fmus/: they build (cached), validate, rebuild from their sources, and implement
the airframe (1)-(3) with the parameters of the paper."""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from quadform.errors import QuadformError
from quadform.fmu import build as fmubuild
from quadform.fmu.build import MODELS, build_fmu, build_fmus, fmi_versions
from quadform_blocks.plant import coriolis
from tests.support.fmu import rebuilt_from_sources

ALL = [f"{m}_fmi{v}" for m in MODELS for v in fmi_versions(m)]


@pytest.fixture(scope="session")
def fmus() -> dict[str, Path]:
    return {p.stem: p for p in build_fmus()}


def test_build_makes_every_fmu(fmus):
    assert sorted(fmus) == sorted(ALL)
    for p in fmus.values():
        assert p.is_file() and zipfile.is_zipfile(p)


@pytest.mark.parametrize("name", ALL)
def test_validate_fmu_finds_no_problem(fmus, name):
    assert validate_fmu(str(fmus[name])) == []


@pytest.mark.parametrize("name", ALL)
def test_fmpy_validate_cli_passes(fmus, name, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "fmpy", "validate", str(fmus[name])],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "No problems found" in proc.stdout


def test_validation_would_catch_an_undeclared_unit(fmus, tmp_path):
    """The check above can fail: the same FMU without <UnitDefinitions> is rejected."""
    broken = tmp_path / "broken.fmu"
    with zipfile.ZipFile(fmus["quadrotor_fmi2"]) as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = re.sub(rb"<UnitDefinitions>.*?</UnitDefinitions>\s*", b"", data, flags=re.S)
            dst.writestr(item, data)
    problems = validate_fmu(str(broken))
    assert any('unit "N"' in p for p in problems), problems
    proc = subprocess.run([sys.executable, "-m", "fmpy", "validate", str(broken)], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode != 0


@pytest.mark.parametrize("fmi", [2, 3])
def test_zip_layout(fmus, fmi):
    with zipfile.ZipFile(fmus[f"quadrotor_fmi{fmi}"]) as zf:
        names = set(zf.namelist())
    plat = fmpy.platform if fmi == 2 else fmpy.platform_tuple
    assert f"binaries/{plat}/quadrotor{fmpy.sharedLibraryExtension}" in names
    assert {"sources/model.c", "sources/model.h", "sources/instance.c", f"sources/fmi{fmi}.c"} <= names
    assert ("sources/buildDescription.xml" in names) == (fmi == 3)
    assert f"sources/fmi{5 - fmi}.c" not in names


@pytest.mark.parametrize("fmi", [2, 3])
def test_quadrotor_description_has_the_paper_parameters(fmus, fmi):
    md = read_model_description(str(fmus[f"quadrotor_fmi{fmi}"]))
    assert md.modelExchange is not None and md.coSimulation is not None
    v = {x.name: x for x in md.modelVariables}
    expect = {"m": (4.34, "kg"), "Jx": (0.082, "kg.m2"), "Jy": (0.0845, "kg.m2"), "Jz": (0.1377, "kg.m2"),
              "g": (9.8, "m/s2"), "F_min": (20.0, "N"), "F_max": (100.0, "N"), "cs_step": (1e-3, "s")}
    for name, (start, unit) in expect.items():
        assert v[name].causality == "parameter" and float(v[name].start) == start and v[name].unit == unit, name
    ins = [x.name for x in md.modelVariables if x.causality == "input"]
    assert ins == ["F", "tau_1", "tau_2", "tau_3", "d_1", "d_2", "d_3", "tau_d_1", "tau_d_2", "tau_d_3"]
    assert [v[n].unit for n in ("F", "tau_1", "d_1", "tau_d_1")] == ["N", "N.m", "N", "N.m"]
    outs = [u.variable.name for u in md.outputs]
    assert outs == ["x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "dphi", "dtheta", "dpsi"]
    assert all(u.dependencies is not None and all(d.causality != "input" for d in u.dependencies) for u in md.outputs)
    assert [d.variable.derivative.name for d in md.derivatives] == outs
    units = {u.name: u.baseUnit for u in md.unitDefinitions}
    assert (units["N"].kg, units["N"].m, units["N"].s) == (1, 1, -2)
    assert (units["N.m"].kg, units["N.m"].m, units["N.m"].s) == (1, 2, -2)


def test_cache_skips_unchanged_sources(tmp_path, monkeypatch):
    calls = []
    real = fmubuild._compile
    monkeypatch.setattr(fmubuild, "_compile", lambda *a, **k: (calls.append(a), real(*a, **k)))
    first = build_fmu("pointmass", 2, tmp_path)
    assert len(calls) == 1
    again = build_fmu("pointmass", 2, tmp_path)
    assert again == first and len(calls) == 1  # unchanged: not recompiled
    (tmp_path / ".pointmass_fmi2.fmu.sha256").write_text("stale\n")
    build_fmu("pointmass", 2, tmp_path)
    assert len(calls) == 2  # hash differs: rebuilt
    assert validate_fmu(str(first)) == []


def test_same_sources_give_the_same_fmu_bytes(tmp_path):
    a = build_fmu("quadrotor", 3, tmp_path / "a")
    b = build_fmu("quadrotor", 3, tmp_path / "b")
    assert a.read_bytes() == b.read_bytes()


def test_no_compiler_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setenv("CC", "no-such-compiler")
    with pytest.raises(QuadformError, match="no C compiler found"):
        build_fmus("2", tmp_path / "out")


def test_bad_fmi_version_is_rejected(tmp_path):
    with pytest.raises(QuadformError, match="must be 2, 3 or all"):
        build_fmus("4", tmp_path)


@pytest.mark.skipif(shutil.which("cmake") is None, reason="fmpy compile needs cmake (pip install cmake)")
@pytest.mark.parametrize("fmi", [2, 3])
def test_fmpy_compile_rebuilds_from_sources(fmus, fmi, tmp_path):
    """The sources/ in the FMU are enough: strip the binary, `fmpy compile`, same results."""
    stripped = rebuilt_from_sources(fmus[f"quadrotor_fmi{fmi}"], tmp_path)
    kw = dict(fmi_type="CoSimulation", stop_time=0.5, output_interval=1e-3,
              start_values={"F": 55.0, "tau_1": 0.01, "tau_2": -0.02, "tau_3": 0.005})
    ref = simulate_fmu(str(fmus[f"quadrotor_fmi{fmi}"]), **kw)
    new = simulate_fmu(str(stripped), **kw)
    for name in ("x", "z", "phi", "dpsi"):
        np.testing.assert_allclose(new[name], ref[name], rtol=0, atol=1e-12)


# -- the model (1)-(3) inside the FMU ---------------------------------------------------------
@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("F, u", [(200.0, 100.0), (0.0, 20.0), (60.0, 60.0)])
def test_thrust_is_saturated_inside(fmus, fmi, F, u):
    """(3): vertical climb with commanded F gives z(t) = (u(F)/m - g) t^2 / 2 (RK4 is exact here)."""
    r = simulate_fmu(str(fmus[f"quadrotor_fmi{fmi}"]), fmi_type="CoSimulation", stop_time=1.0, output_interval=1e-3,
                     start_values={"F": F})
    assert r["z"][-1] == pytest.approx(0.5 * (u / 4.34 - 9.8), rel=1e-12)


@pytest.mark.parametrize("fmi", [2, 3])
def test_torque_gives_exact_quadratic_roll(fmus, fmi):
    r = simulate_fmu(str(fmus[f"quadrotor_fmi{fmi}"]), fmi_type="CoSimulation", stop_time=2.0, output_interval=1e-2,
                     start_values={"F": 42.532, "tau_1": 0.01, "cs_step": 1e-3})
    assert r["phi"][-1] == pytest.approx(0.5 * 0.01 / 0.082 * 4.0, rel=1e-12)


@pytest.mark.parametrize("fmi", [2, 3])
def test_coriolis_first_entry_is_physical(fmus, fmi, tmp_path):
    """C(q') of (2): ddphi = (Jy - Jz) th' psi' / Jx, as coriolis(..., "physical") in the native plant."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Model
    from fmpy.fmi3 import FMU3Model

    path = fmus[f"quadrotor_fmi{fmi}"]
    md = read_model_description(str(path))
    cls = FMU2Model if fmi == 2 else FMU3Model
    fmu = cls(guid=md.guid, unzipDirectory=extract(str(path), tmp_path), modelIdentifier="quadrotor", instanceName="c")
    fmu.instantiate()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    setter = fmu.setReal if fmi == 2 else fmu.setFloat64
    getter = fmu.getReal if fmi == 2 else fmu.getFloat64
    if fmi == 2:
        fmu.setupExperiment(startTime=0.0)
    setter([vr["dphi0"], vr["dtheta0"], vr["dpsi0"], vr["F"]], [0.3, 1.0, 2.0, 50.0])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    dd = getter([vr["der(dphi)"], vr["der(dtheta)"], vr["der(dpsi)"]])
    fmu.terminate()
    fmu.freeInstance()
    J = np.array([0.082, 0.0845, 0.1377])
    np.testing.assert_allclose(dd, coriolis(np.array([0.3, 1.0, 2.0]), J, "physical") / J, rtol=1e-15)
    # and not the printed (Jx - Jz) form: the two differ by (Jy - Jx) th' psi' / Jx = 0.061 rad/s^2 here
    assert abs(dd[0] - coriolis(np.array([0.3, 1.0, 2.0]), J, "as_printed")[0] / J[0]) > 0.05


@pytest.mark.parametrize("fmi", [2, 3])
def test_fmu_state_round_trip(fmus, fmi, tmp_path):
    """get/set/serialize FMU state: rewinding and replaying gives the same outputs."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    path = fmus[f"quadrotor_fmi{fmi}"]
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = (FMU2Slave if fmi == 2 else FMU3Slave)(guid=md.guid, unzipDirectory=extract(str(path), tmp_path),
                                                  modelIdentifier="quadrotor", instanceName="s")
    fmu.instantiate()
    setter = fmu.setReal if fmi == 2 else fmu.setFloat64
    getter = fmu.getReal if fmi == 2 else fmu.getFloat64
    if fmi == 2:
        fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    out = [vr[n] for n in ("x", "y", "z", "phi", "dpsi")]

    def run(t0: float, n: int) -> list[float]:
        for k in range(n):
            t = t0 + k * 0.01
            setter([vr["F"], vr["tau_1"], vr["tau_3"]], [50 + 10 * np.sin(t), 0.01 * np.cos(3 * t), 0.004])
            fmu.doStep(t, 0.01)
        return getter(out)

    run(0.0, 50)
    state = fmu.getFMUState()
    blob = fmu.serializeFMUState(state)
    y1 = run(0.5, 50)
    fmu.setFMUState(state)
    y2 = run(0.5, 50)
    restored = fmu.deserializeFMUState(blob)
    fmu.setFMUState(restored)
    y3 = run(0.5, 50)
    assert y1 == y2 == y3
    fmu.freeFMUState(state)
    fmu.freeFMUState(restored)
    fmu.terminate()
    fmu.freeInstance()
    assert abs(y1[3]) > 1e-3  # the replayed stretch did move the airframe

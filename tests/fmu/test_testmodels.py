"""The third-party-style test FMUs of fmus/testmodels/ (hand-written modelDescription.xml, built by
quadform.fmu.build with the framework of fmus/testmodels/common/), checked through fmpy only: they
validate, and fmpy.simulate_fmu (ME with CVode, CS) reproduces closed forms of each model."""
from __future__ import annotations

import math
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, FMU2Slave, fmi2Discard, fmi2LastSuccessfulTime, fmi2Terminated
from fmpy.fmi3 import FMU3Model, FMU3Slave
from fmpy.validation import validate_fmu
from scipy.linalg import expm

from quadform.errors import QuadformError
from quadform.fmu.build import FMUS_DIR, build_fmu, build_fmus, built_fmu, fmi_versions
from tests.support.fmu import rebuilt_from_sources

TESTMODELS = ["bouncingball", "stair", "stopper", "typesdemo", "arrays", "tunable"]
NAMES = [f"{m}_fmi{v}" for m in TESTMODELS for v in fmi_versions(m)]
RTOL = 1e-9  # CVode relative tolerance used for every ME run below


@pytest.fixture(scope="module")
def fmus() -> dict[str, Path]:
    return {p.stem: p for p in build_fmus(models=TESTMODELS)}


def sim(fmus: dict[str, Path], model: str, fmi: int, kind: str, **kw) -> np.ndarray:
    if kind == "ModelExchange":
        kw.setdefault("relative_tolerance", RTOL)
    return simulate_fmu(str(fmus[f"{model}_fmi{fmi}"]), fmi_type=kind, **kw)


# -- build, description, validation -------------------------------------------------------------
def test_every_model_builds_for_the_versions_it_ships(fmus):
    assert sorted(fmus) == sorted(NAMES)
    assert fmi_versions("arrays") == (3,) and all(fmi_versions(m) == (2, 3) for m in TESTMODELS if m != "arrays")
    with pytest.raises(QuadformError, match="'arrays' is built for FMI 3 only"):
        build_fmu("arrays", 2)
    with pytest.raises(QuadformError, match="not an FMU quadform builds"):
        built_fmu("arrays_fmi2.fmu")
    assert built_fmu("bouncingball_fmi2.fmu") == fmus["bouncingball_fmi2"]  # the "@bouncingball_fmi2.fmu" of scenarios


def test_a_description_whose_token_differs_from_model_h_is_one_clear_error(tmp_path, monkeypatch):
    from quadform.fmu import build as fmubuild

    shutil.copytree(FMUS_DIR, tmp_path / "fmus", ignore=shutil.ignore_patterns("__pycache__"))
    xml = tmp_path / "fmus" / "testmodels" / "tunable" / "fmi3" / "modelDescription.xml"
    xml.write_text(xml.read_text().replace("0bba11000006", "0bba11000099"))
    monkeypatch.setattr(fmubuild, "FMUS_DIR", tmp_path / "fmus")
    with pytest.raises(QuadformError, match=r"tunable/fmi3/modelDescription\.xml: instantiationToken .* differs from TM_TOKEN") as e:
        build_fmu("tunable", 3, tmp_path / "out")
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validates(fmus, name, tmp_path):
    assert validate_fmu(str(fmus[name])) == []
    proc = subprocess.run([sys.executable, "-m", "fmpy", "validate", str(fmus[name])], capture_output=True, text=True,
                          cwd=tmp_path)
    assert proc.returncode == 0 and "No problems found" in proc.stdout, proc.stdout + proc.stderr


@pytest.mark.parametrize("name", NAMES)
def test_the_fmu_carries_its_sources(fmus, name):
    fmi = int(name[-1])
    with zipfile.ZipFile(fmus[name]) as zf:
        names = set(zf.namelist())
        assert {"sources/model.c", "sources/model.h", "sources/tm.h", "sources/tm_core.c", f"sources/tm_fmi{fmi}.c"} <= names
        assert ("sources/buildDescription.xml" in names) == (fmi == 3)
        md = zf.read("modelDescription.xml").decode()
    model = name.rsplit("_", 1)[0]
    shipped = FMUS_DIR / "testmodels" / model / f"fmi{fmi}" / "modelDescription.xml"
    assert md == shipped.read_text()  # the hand-written description, as is


def v(md, name):
    return {x.name: x for x in md.modelVariables}[name]


@pytest.mark.parametrize("fmi", [2, 3])
def test_descriptions_state_types_causality_and_starts(fmus, fmi):
    real, integer = ("Real", "Integer") if fmi == 2 else ("Float64", "Int32")
    bb = read_model_description(str(fmus[f"bouncingball_fmi{fmi}"]))
    assert bb.numberOfEventIndicators == 1 and bb.numberOfContinuousStates == 2
    for name, causality, variability, initial, start, unit in [
            ("h", "output", "continuous", "exact", "1", "m"), ("v", "output", "continuous", "exact", "0", "m/s"),
            ("g", "parameter", "fixed", "exact", "9.81", "m/s2"), ("e", "parameter", "tunable", "exact", "0.7", "1"),
            ("v_min", "parameter", "fixed", "exact", "0.1", "m/s")]:
        x = v(bb, name)
        assert (x.type, x.causality, x.variability, x.initial, x.start, x.unit) == (real, causality, variability, initial, start, unit)
    assert [d.variable.name for d in bb.derivatives] == ["der(h)", "der(v)"]
    assert [d.variable.derivative.name for d in bb.derivatives] == ["h", "v"]
    assert [u.variable.name for u in bb.outputs] == ["h", "v"]

    st = read_model_description(str(fmus[f"stair_fmi{fmi}"]))
    assert st.modelExchange.needsCompletedIntegratorStep and st.numberOfContinuousStates == 0
    assert [(v(st, n).type, v(st, n).causality, v(st, n).start) for n in ("counter", "steps", "event_every", "step_events")] == [
        (integer, "output", "1"), (integer, "output", "0"), (integer, "parameter", "0"), (integer, "output", "0")]

    td = read_model_description(str(fmus[f"typesdemo_fmi{fmi}"]))
    types = {x.name: x.type for x in td.modelVariables}
    assert types["enum_in"] == types["enum_out"] == "Enumeration" and types["label"] == types["label_out"] == "String"
    assert types["bool_in"] == "Boolean" and types["int_in"] == integer and types["real_discrete_in"] == real
    assert v(td, "real_discrete_in").variability == "discrete" and v(td, "real_in").variability == "continuous"
    assert [(i.name, int(i.value)) for i in v(td, "enum_in").declaredType.items] == [("Off", 1), ("Slow", 2), ("Fast", 3)]
    assert v(td, "label").start == "quadform" and v(td, "enum_in").start == "1"
    if fmi == 3:
        assert (types["f32_in"], types["u8_in"], types["i64_in"]) == ("Float32", "UInt8", "Int64")
    else:
        assert "f32_in" not in types

    sp = read_model_description(str(fmus[f"stopper_fmi{fmi}"]))
    assert sp.modelExchange is not None and sp.coSimulation is not None
    tu = read_model_description(str(fmus[f"tunable_fmi{fmi}"]))
    assert (v(tu, "k").variability, v(tu, "b").variability, v(tu, "offset").variability) == ("tunable", "fixed", "fixed")


def _parse_start(var) -> list:
    words = var.start.split() if var.type != "String" else [var.start]
    if var.type in ("Real", "Float64", "Float32"):
        return [float(w) for w in words]
    if var.type == "Boolean":
        return [w == "true" for w in words]
    return words if var.type == "String" else [int(w) for w in words]


@pytest.mark.parametrize("name", NAMES)
def test_every_declared_variable_is_readable_with_its_type_size_and_start(fmus, name, tmp_path):
    """The hand-written description and the C variable table agree: each variable reads through
    the getter of its declared type with its declared number of elements (the FMU rejects a wrong
    type, an unknown value reference or a wrong count), and every start value is what the FMU has."""
    fmi = int(name[-1])
    s, md = _in_initialization(fmus[name], tmp_path, "cs")
    for var in md.modelVariables:
        kind = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer" if fmi == 2 else "Int64"}.get(var.type, var.type)
        n = int(np.prod(var.shape)) if var.shape else 1
        get = getattr(s, f"get{kind}")
        got = get([var.valueReference]) if fmi == 2 else get([var.valueReference], nValues=n)
        assert len(got) == n, var.name
        got = [g.decode() if isinstance(g, bytes) else g for g in got]
        if var.start is not None:
            assert got == _parse_start(var), var.name
    s.exitInitializationMode()
    s.terminate()
    s.freeInstance()


@pytest.mark.parametrize("name", NAMES)
def test_what_may_be_set_when_follows_the_description(fmus, name, tmp_path):
    """In initialization mode every input, parameter and initial="exact" variable is settable and
    nothing calculated is; in CS step mode only inputs and tunable parameters are (the standards'
    rules for fmi*Set*; the C table's TM_SET_* flags must agree with causality/variability/initial)."""
    fmi = int(name[-1])
    s, md = _in_initialization(fmus[name], tmp_path, "cs")
    variables = [x for x in md.modelVariables if x.causality != "independent"]

    def settable(var) -> bool:
        kind = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer" if fmi == 2 else "Int64"}.get(var.type, var.type)
        n = int(np.prod(var.shape)) if var.shape else 1
        values = getattr(s, f"get{kind}")([var.valueReference]) if fmi == 2 else getattr(s, f"get{kind}")([var.valueReference], nValues=n)
        values = [x.decode() if isinstance(x, bytes) else x for x in values]
        try:
            getattr(s, f"set{kind}")([var.valueReference], values)
        except FMICallException:
            return False
        return True

    for var in variables:
        expect = var.causality in ("input", "parameter") or var.initial == "exact"
        assert settable(var) == expect, (var.name, "initialization mode")
    s.exitInitializationMode()
    for var in variables:
        expect = var.causality == "input" or var.variability == "tunable"
        assert settable(var) == expect, (var.name, "step mode")
    s.terminate()
    s.freeInstance()


def test_arrays_description_has_dimensions(fmus):
    md = read_model_description(str(fmus["arrays_fmi3"]))
    shapes = {x.name: x.shape for x in md.modelVariables}
    assert (shapes["x"], shapes["der(x)"], shapes["u"], shapes["A"], shapes["B"], shapes["y"], shapes["M"]) == (
        (3,), (3,), (2,), (3, 3), (3, 2), (3,), (2, 2))
    assert md.numberOfContinuousStates == 3 and v(md, "x").start == "1 0 0"


# -- bouncingball --------------------------------------------------------------------------------
H0, G, E, V_MIN = 1.0, 9.81, 0.7, 0.1


def bounces() -> list[float]:
    """Closed form: t_1 = sqrt(2 h0/g), v_1 = g t_1, t_{n+1} = t_n + 2 e^n v_1/g, up to the bounce
    after which e^n v_1 < v_min (the ball rests)."""
    t, v1 = [math.sqrt(2 * H0 / G)], math.sqrt(2 * G * H0)
    n = 1
    while E**n * v1 >= V_MIN:
        t.append(t[-1] + 2 * E**n * v1 / G)
        n += 1
    return t


def ball(t: np.ndarray) -> np.ndarray:
    """h(t) of the closed-form motion (piecewise parabolas between the bounces, 0 after the last)."""
    tb, v1 = bounces(), math.sqrt(2 * G * H0)
    h = np.where(t < tb[0], H0 - G * t**2 / 2, 0.0)
    for n in range(1, len(tb)):
        s = t - tb[n - 1]
        vn = E**n * v1
        h = np.where((t >= tb[n - 1]) & (t < tb[n]), vn * s - G * s**2 / 2, h)
    return h


@pytest.mark.parametrize("fmi", [2, 3])
def test_bouncingball_me_bounce_times_and_apex_heights(fmus, fmi):
    r = sim(fmus, "bouncingball", fmi, "ModelExchange", stop_time=3.0, output_interval=0.01)
    t = r["time"]
    events = t[1:][np.diff(t) == 0]  # fmpy records every event twice (before/after, same time)
    expect = bounces()
    assert len(expect) == 11
    assert len(events) == len(expect)  # one event per bounce, none once the ball rests
    # CVode (rtol 1e-9) locates the roots; the state error it carries from bounce to bounce grows
    # with the bounces but stays well below 1e-6 s (measured 8e-8 s at the 11th bounce)
    np.testing.assert_allclose(events, expect, rtol=0, atol=1e-6)
    rest = t > expect[-1] + 1e-6
    assert np.all(r["h"][rest] == 0.0) and np.all(r["v"][rest] == 0.0)
    # apex n (between bounce n and n+1) is e^(2n) h0; on the 0.01 s output grid the sampled
    # maximum misses the apex by at most g (0.005)^2 / 2 = 1.2e-4 m
    for n in range(1, 5):
        between = (t > expect[n - 1]) & (t < expect[n])
        assert abs(r["h"][between].max() - E ** (2 * n) * H0) < 1.3e-4
    assert abs(r["h"][t < expect[0]].max() - H0) < 1e-12  # starts at rest at h0


@pytest.mark.parametrize("fmi", [2, 3])
def test_bouncingball_me_event_mode_changes_the_states(fmus, fmi, tmp_path):
    """Below the ground and falling, the event update bounces (v := -e v, h := 0) and reports
    valuesOfContinuousStatesChanged; below v_min the ball rests with zero derivatives."""
    from ctypes import POINTER, c_double

    m, md = _in_initialization(fmus[f"bouncingball_fmi{fmi}"], tmp_path, "me", "m")
    m.exitInitializationMode()
    update = m.newDiscreteStates if fmi == 2 else m.updateDiscreteStates
    assert not update()[3]  # nothing to do at h = 1
    m.enterContinuousTimeMode()
    x, dx, z = np.zeros(2), np.zeros(2), np.zeros(1)
    ptr = lambda a: a.ctypes.data_as(POINTER(c_double))  # noqa: E731
    derivatives = m.getDerivatives if fmi == 2 else m.getContinuousStateDerivatives

    def event(h: float, v: float) -> bool:
        x[:] = h, v
        m.setContinuousStates(ptr(x), 2)
        m.getEventIndicators(ptr(z), 1)
        assert z[0] == h  # z = h
        m.enterEventMode()
        changed = bool(update()[3])  # valuesOfContinuousStatesChanged
        m.enterContinuousTimeMode()
        m.getContinuousStates(ptr(x), 2)
        derivatives(ptr(dx), 2)
        return changed

    # the bounce restarts the ball at h = DBL_MIN (z > 0 again: leaving the floor is no second crossing)
    assert event(-1e-9, -4.0) and x.tolist() == [sys.float_info.min, pytest.approx(2.8, abs=1e-15)] and dx.tolist() == [x[1], -G]
    assert not event(0.5, 1.0) and x.tolist() == [0.5, 1.0]  # in the air: no change
    assert event(-1e-9, -0.1) and x.tolist() == [0.0, 0.0] and dx.tolist() == [0.0, 0.0]  # 0.07 < v_min: rests
    m.terminate()
    m.freeInstance()


@pytest.mark.parametrize("fmi", [2, 3])
def test_bouncingball_cs_is_the_closed_form(fmus, fmi):
    r = sim(fmus, "bouncingball", fmi, "CoSimulation", stop_time=3.0, output_interval=0.01)
    # doStep solves the parabolas in closed form: only rounding separates it from ball(t)
    np.testing.assert_allclose(r["h"], ball(r["time"]), rtol=0, atol=1e-9)
    assert r["h"][-1] == 0.0 and r["v"][-1] == 0.0


@pytest.mark.parametrize("fmi", [2, 3])
def test_bouncingball_cs_takes_the_tunable_restitution(fmus, fmi):
    r = sim(fmus, "bouncingball", fmi, "CoSimulation", stop_time=1.0, output_interval=0.01, start_values={"e": 0.5})
    t1 = math.sqrt(2 * H0 / G)
    v1 = 0.5 * G * t1
    s = r["time"] - t1
    after = (s > 0) & (s < 2 * v1 / G)  # up to the second bounce
    np.testing.assert_allclose(r["h"][after], v1 * s[after] - G * s[after] ** 2 / 2, atol=1e-9)


# -- stair ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("fmi", [2, 3])
def test_stair_me_time_events_and_step_events(fmus, fmi):
    calls: list[str] = []
    r = sim(fmus, "stair", fmi, "ModelExchange", stop_time=4.5, output_interval=0.25, start_values={"event_every": 3},
            fmi_call_logger=calls.append)
    t, counter = r["time"], r["counter"]
    off = np.abs(t - np.round(t)) > 1e-9
    assert np.all(counter[off] == 1 + np.floor(t[off]))  # steps up at the integers, only there
    for k in (1, 2, 3, 4):
        at = np.flatnonzero(np.abs(t - k) < 1e-12)
        assert counter[at[0]] == k and counter[at[-1]] == k + 1  # before and after the time event
    completed = sum("CompletedIntegratorStep(" in c for c in calls)
    assert completed > 0 and r["steps"][-1] == completed  # steps counts the calls fmpy made
    assert r["step_events"][-1] == completed // 3  # every 3rd call asked for an event


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("interval", [0.25, 0.4])  # time events on, and between, communication points
def test_stair_cs_counts_the_integers(fmus, fmi, interval):
    r = sim(fmus, "stair", fmi, "CoSimulation", stop_time=4.0, output_interval=interval)
    # an event at the end of a step is handled within it: counter(t) = 1 + floor(t) at every point
    np.testing.assert_array_equal(r["counter"], 1 + np.floor(r["time"] + 1e-9))
    assert r["steps"][-1] == 0 and r["step_events"][-1] == 0  # completedIntegratorStep is ME only


# -- stopper -------------------------------------------------------------------------------------
@pytest.mark.parametrize("fmi", [2, 3])
def test_stopper_ends_the_simulation_at_t_stop(fmus, fmi):
    # FMI 2: doStep [1.4, 1.6] returns fmi2Discard; fmpy then reads fmi2Terminated (true) and
    # fmi2LastSuccessfulTime (1.5), records a last row at 1.5 and leaves its loop cleanly.
    # FMI 3 with early_return_allowed: doStep returns earlyReturn = terminateSimulation = true and
    # lastSuccessfulTime = 1.5; fmpy records the row at 1.5 and stops.
    kw = {"early_return_allowed": True} if fmi == 3 else {}
    r = sim(fmus, "stopper", fmi, "CoSimulation", stop_time=3.0, output_interval=0.2, **kw)
    assert r["time"][-1] == pytest.approx(1.5, abs=1e-12) and r["x"][-1] == pytest.approx(1.5, abs=1e-12)
    np.testing.assert_allclose(r["x"], r["time"], atol=1e-12)  # x' = 1 up to the stop
    assert np.all(r["time"] <= 1.5 + 1e-12)


@pytest.mark.parametrize("fmi", [2, 3])
def test_stopper_me_terminates_at_the_time_event(fmus, fmi):
    # ME: t_stop is a time event (nextEventTime); its event update sets terminateSimulation, on
    # which fmpy leaves the loop at t = 1.5 (after recording the event row)
    r = sim(fmus, "stopper", fmi, "ModelExchange", stop_time=3.0, output_interval=0.2)
    assert r["time"][-1] == pytest.approx(1.5, abs=1e-12)
    np.testing.assert_allclose(r["x"], r["time"], atol=1e-9)  # CVode on x' = 1 (exact up to rounding)


def test_stopper_fmi3_without_early_return_stops_at_the_step_end(fmus):
    # without earlyReturnAllowed the FMU does not return early: it reports terminateSimulation at
    # the end of the step with x frozen at t_stop; fmpy records that row (t = 1.6, x = 1.5) and stops
    r = sim(fmus, "stopper", 3, "CoSimulation", stop_time=3.0, output_interval=0.2)
    assert r["time"][-1] == pytest.approx(1.6) and r["x"][-1] == pytest.approx(1.5, abs=1e-12)


def _unzipped(fmu: Path, tmp_path: Path) -> tuple[str, object]:
    return extract(str(fmu), str(tmp_path / fmu.stem)), read_model_description(str(fmu))


def _in_initialization(fmu: Path, tmp_path: Path, kind: str, name: str = "c") -> tuple[object, object]:
    """(fmpy instance of ``fmu`` in initialization mode at t = 0, its model description);
    ``kind``: "me" or "cs"."""
    d, md = _unzipped(fmu, tmp_path)
    fmi = int(fmu.stem[-1])
    cls = {(2, "me"): FMU2Model, (3, "me"): FMU3Model, (2, "cs"): FMU2Slave, (3, "cs"): FMU3Slave}[(fmi, kind)]
    f = cls(guid=md.guid, unzipDirectory=d, modelIdentifier=fmu.stem.rsplit("_", 1)[0], instanceName=name)
    f.instantiate()
    if fmi == 2:
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
    else:
        f.enterInitializationMode(startTime=0.0)
    return f, md


def test_stopper_fmi2_status_functions(fmus, tmp_path):
    d, md = _unzipped(fmus["stopper_fmi2"], tmp_path)
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="stopper", instanceName="s")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(0.0, 1.0)
    with pytest.raises(FMICallException) as e:
        s.doStep(1.0, 1.0)
    assert e.value.status == fmi2Discard
    assert s.getBooleanStatus(fmi2Terminated) and s.getRealStatus(fmi2LastSuccessfulTime) == 1.5
    assert s.getReal([1]) == [1.5]
    s.terminate()
    s.freeInstance()


def test_stopper_fmi3_do_step_flags(fmus, tmp_path):
    d, md = _unzipped(fmus["stopper_fmi3"], tmp_path)
    s = FMU3Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="stopper", instanceName="s")
    s.instantiate(earlyReturnAllowed=True)
    s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()
    assert s.doStep(0.0, 1.0) == (False, False, False, 1.0)
    event, terminate, early, last = s.doStep(1.0, 1.0)
    assert (event, terminate, early, last) == (False, True, True, 1.5)
    assert s.getFloat64([1]) == [1.5]
    s.terminate()
    s.freeInstance()


# -- typesdemo -----------------------------------------------------------------------------------
def typesdemo_input(fmi: int) -> np.ndarray:
    """Every input piecewise constant with one jump at t = 0.5 (an input event for fmpy)."""
    a = dict(real_in=2.0, real_discrete_in=0.25, int_in=3, bool_in=False, enum_in=1, f32_in=1.5, u8_in=255, i64_in=-2**62)
    b = dict(real_in=-1.0, real_discrete_in=-0.5, int_in=-4, bool_in=True, enum_in=3, f32_in=0.1, u8_in=7, i64_in=2**62)
    dt = [("time", np.float64), ("real_in", np.float64), ("real_discrete_in", np.float64), ("int_in", np.int32),
          ("bool_in", np.bool_), ("enum_in", np.int32)]
    if fmi == 3:
        dt += [("f32_in", np.float32), ("u8_in", np.uint8), ("i64_in", np.int64)]
    names = [n for n, _ in dt[1:]]
    rows = [(t, *(x[n] for n in names)) for t, x in ((0.0, a), (0.5, a), (0.5, b), (1.0, b))]
    return np.array(rows, dtype=dt)


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("kind", ["ModelExchange", "CoSimulation"])
def test_typesdemo_outputs_follow_the_inputs(fmus, fmi, kind):
    outs = ["real_out", "int_out", "bool_out", "enum_out", "x"] + (["f32_out", "u8_out", "i64_out"] if fmi == 3 else [])
    r = sim(fmus, "typesdemo", fmi, kind, stop_time=1.0, output_interval=0.05, input=typesdemo_input(fmi), output=outs)
    t = r["time"]
    before, after = t < 0.5 - 1e-9, t > 0.5 + 1e-9
    assert before.sum() >= 9 and after.sum() >= 9
    for mask, real_in, real_d, int_in, bool_in, enum_in in ((before, 2.0, 0.25, 3, False, 1), (after, -1.0, -0.5, -4, True, 3)):
        assert np.all(r["real_out"][mask] == real_in + real_d)
        assert np.all(r["int_out"][mask] == 2 * int_in) and np.all(r["bool_out"][mask] == (not bool_in))
        assert np.all(r["enum_out"][mask] == enum_in)
    if fmi == 3:
        assert np.all(r["f32_out"][before] == np.float32(3.0))
        assert np.all(r["f32_out"][after] == np.float32(2) * np.float32(0.1))  # Float32 arithmetic, exactly
        assert np.all(r["u8_out"][before] == 0) and np.all(r["u8_out"][after] == 8)  # 255 + 1 wraps to 0
        assert np.all(r["i64_out"][before] == -2**62 - 1) and np.all(r["i64_out"][after] == 2**62 - 1)
    # der(x) = real_in: x = 2 t, then 1 - (t - 0.5); ME: CVode (rtol 1e-9) on a linear x (measured
    # 1e-16); CS: RK4 with the input held over each step is exact for a piecewise-constant input
    x = np.where(t <= 0.5, 2.0 * t, 1.0 - (t - 0.5))
    np.testing.assert_allclose(r["x"], x, rtol=0, atol=1e-7 if kind == "ModelExchange" else 1e-12)


@pytest.mark.parametrize("fmi", [2, 3])
def test_typesdemo_string_parameter_reaches_label_out(fmus, fmi, tmp_path):
    """fmpy's recorder has no String columns: read label_out through the FMI getters."""
    d, md = _unzipped(fmus[f"typesdemo_fmi{fmi}"], tmp_path)
    cls = FMU2Slave if fmi == 2 else FMU3Slave
    s = cls(guid=md.guid, unzipDirectory=d, modelIdentifier="typesdemo", instanceName="t")
    s.instantiate()
    if fmi == 2:
        s.setupExperiment(startTime=0.0)
    assert s.getString([13]) == [b"quadform"] or s.getString([13]) == ["quadform"]
    s.setString([12], ["hello fmi"])
    s.enterInitializationMode() if fmi == 2 else s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()
    assert [x.decode() if isinstance(x, bytes) else x for x in s.getString([12, 13])] == ["hello fmi", "hello fmi"]
    with pytest.raises(FMICallException):
        s.setString([12], ["too late"])  # a fixed parameter after initialization
    s.terminate()
    s.freeInstance()


# -- arrays --------------------------------------------------------------------------------------
A = np.array([[-1.0, 1.0, 0.0], [0.0, -2.0, 1.0], [0.0, 0.0, -3.0]])
B = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, -1.0]])
U = np.array([1.0, -0.5])


def linear(t: np.ndarray) -> np.ndarray:
    """x(t) of dx = A x + B u, x(0) = (1, 0, 0), u constant: the exponential of the augmented
    matrix [[A, B u], [0, 0]] applied to (x0, 1)."""
    aug = np.zeros((4, 4))
    aug[:3, :3], aug[:3, 3] = A, B @ U
    return np.array([(expm(aug * s) @ np.array([1.0, 0.0, 0.0, 1.0]))[:3] for s in t])


@pytest.mark.parametrize("kind", ["ModelExchange", "CoSimulation"])
def test_arrays_follow_the_matrix_exponential(fmus, kind):
    u = np.array([(0.0, U), (2.0, U)], dtype=[("time", np.float64), ("u", np.float64, (2,))])
    r = sim(fmus, "arrays", 3, kind, stop_time=2.0, output_interval=0.05, input=u, output=["x", "y", "M"])
    x = linear(r["time"])
    # ME: CVode at rtol 1e-9 (error measured 7e-9); CS: RK4 with 1 ms sub-steps (measured 1e-13)
    np.testing.assert_allclose(r["x"], x, rtol=0, atol=1e-7 if kind == "ModelExchange" else 1e-10)
    np.testing.assert_array_equal(r["y"], r["x"])
    assert r["M"].shape == (len(r["time"]), 2, 2)
    np.testing.assert_array_equal(r["M"][:, 0, 0], r["x"][:, 0])
    np.testing.assert_array_equal(r["M"][:, 0, 1], r["x"][:, 1])
    np.testing.assert_array_equal(r["M"][:, 1, 0], r["x"][:, 2])
    assert np.all(r["M"][:, 1, 1] == U[0])


def test_arrays_parameters_are_settable_matrices(fmus):
    a2 = np.diag([-0.5, -1.0, -2.0])
    r = sim(fmus, "arrays", 3, "CoSimulation", stop_time=1.0, output_interval=0.1, start_values={"A": a2.ravel().tolist()},
            output=["x"])
    np.testing.assert_allclose(r["x"][:, 0], np.exp(-0.5 * r["time"]), atol=1e-10)  # u = 0, x0 = e_1


# -- tunable -------------------------------------------------------------------------------------
def tunable_closed_form(t: np.ndarray, k1: float, k2: float, b: float, t_switch: float = 1.0) -> np.ndarray:
    """der(x) = -k x + b from x(0) = 1 with k = k1 until t_switch, k2 after."""
    x1 = b / k1 + (1.0 - b / k1) * np.exp(-k1 * np.minimum(t, t_switch))
    s = np.maximum(t - t_switch, 0.0)
    xs = b / k1 + (1.0 - b / k1) * math.exp(-k1 * t_switch)
    return np.where(t <= t_switch, x1, b / k2 + (xs - b / k2) * np.exp(-k2 * s))


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("kind", ["ModelExchange", "CoSimulation"])
def test_tunable_rate_changes_during_the_run(fmus, fmi, kind):
    # fmpy feeds a tunable parameter like a discrete input: ME sets k in event mode at the input
    # event t = 1, CS sets it before the doStep starting at t = 1 (step mode)
    k = np.array([(0.0, 1.0), (1.0, 1.0), (1.0, 3.0), (2.0, 3.0)], dtype=[("time", np.float64), ("k", np.float64)])
    r = sim(fmus, "tunable", fmi, kind, stop_time=2.0, output_interval=0.05, input=k,
            start_values={"b": 0.5, "offset": 2.0})
    x = tunable_closed_form(r["time"], 1.0, 3.0, 0.5)
    # ME: CVode rtol 1e-9 (error measured 2e-8); CS: RK4 with 1 ms sub-steps (measured 1.3e-13)
    np.testing.assert_allclose(r["x"], x, rtol=0, atol=1e-7 if kind == "ModelExchange" else 1e-10)
    np.testing.assert_allclose(r["y"], r["x"] + 2.0, rtol=0, atol=1e-12)
    late = r["time"] > 1.5
    assert np.all(np.abs(r["x"][late] - tunable_closed_form(r["time"][late], 1.0, 1.0, 0.5)) > 1e-3)  # k=3 did act


@pytest.mark.parametrize("fmi", [2, 3])
def test_tunable_k_is_refused_in_continuous_time_mode_and_taken_in_event_mode(fmus, fmi, tmp_path):
    m, md = _in_initialization(fmus[f"tunable_fmi{fmi}"], tmp_path, "me", "m")
    m.exitInitializationMode()
    (m.newDiscreteStates if fmi == 2 else m.updateDiscreteStates)()
    m.enterContinuousTimeMode()
    set_real = m.setReal if fmi == 2 else m.setFloat64
    get_real = m.getReal if fmi == 2 else m.getFloat64
    with pytest.raises(FMICallException):
        set_real([3], [4.0])  # a tunable parameter is not settable in continuous-time mode
    m.enterEventMode()
    set_real([3], [4.0])
    (m.newDiscreteStates if fmi == 2 else m.updateDiscreteStates)()
    m.enterContinuousTimeMode()
    assert get_real([2]) == [-4.0]  # der(x) = -k x with the new k and x = 1
    with pytest.raises(FMICallException):
        set_real([4], [1.0])  # b is fixed
    m.terminate()
    m.freeInstance()


# -- FMU state and rebuild from sources ----------------------------------------------------------
@pytest.mark.parametrize("fmi", [2, 3])
def test_fmu_state_round_trip(fmus, fmi, tmp_path):
    s, md = _in_initialization(fmus[f"bouncingball_fmi{fmi}"], tmp_path, "cs", "b")
    s.exitInitializationMode()
    get_real = s.getReal if fmi == 2 else s.getFloat64
    s.doStep(0.0, 0.3)
    state = s.getFMUState() if fmi == 3 else s.getFMUstate()
    blob = (s.serializeFMUState if fmi == 3 else s.serializeFMUstate)(state)
    s.doStep(0.3, 0.5)
    first = get_real([1, 3])
    (s.setFMUState if fmi == 3 else s.setFMUstate)(state)
    assert get_real([1, 3]) == pytest.approx([H0 - G * 0.09 / 2, -G * 0.3], abs=1e-12)
    s.doStep(0.3, 0.5)
    assert get_real([1, 3]) == first  # the same step from the restored state, bit for bit
    restored = (s.deserializeFMUState if fmi == 3 else s.deSerializeFMUstate)(blob)
    (s.setFMUState if fmi == 3 else s.setFMUstate)(restored)
    s.doStep(0.3, 0.5)
    assert get_real([1, 3]) == first
    s.terminate()
    s.freeInstance()


@pytest.mark.skipif(shutil.which("cmake") is None, reason="fmpy compile needs cmake (pip install cmake)")
@pytest.mark.parametrize("fmi", [2, 3])
def test_fmpy_compile_rebuilds_from_the_shipped_sources(fmus, fmi, tmp_path):
    stripped = rebuilt_from_sources(fmus[f"bouncingball_fmi{fmi}"], tmp_path)
    r = simulate_fmu(str(stripped), fmi_type="CoSimulation", stop_time=3.0, output_interval=0.01)
    np.testing.assert_allclose(r["h"], ball(r["time"]), rtol=0, atol=1e-9)

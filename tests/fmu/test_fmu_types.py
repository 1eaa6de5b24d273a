"""Typed FMU ports (every FMI value type), arrays as vector/matrix ports, start values, tunable
parameters as ports and String parameters/outputs, on hA's test FMUs (typesdemo, arrays,
tunable), against fmpy.simulate_fmu and closed forms; the compiled and Python engines give the
same bits."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu
from scipy.linalg import expm

import quadform
from quadform import Block, Diagram, Simulator, SolverOptions
from quadform.errors import ParamError, QuadformError, ScenarioError, SimulationError
from quadform.fmu import values as V
from quadform.fmu.block import FmuBlock
from quadform.fmu.build import build_fmus
from tests.fmu.test_fmu_errors import rewrite

A = dict(real_in=2.0, real_discrete_in=0.25, int_in=3, bool_in=False, enum_in=2, f32_in=1.5, u8_in=255, i64_in=-2**50)
KINDS = dict(int_in="integer", bool_in="boolean", enum_in="enumeration", u8_in="integer", i64_in="integer")


@pytest.fixture(scope="module")
def fmus() -> dict[str, Path]:
    return {p.stem: p for p in build_fmus(models=["typesdemo", "arrays", "tunable"])}


def inputs(fmi: int) -> list[str]:
    return [n for n in A if fmi == 3 or n not in ("f32_in", "u8_in", "i64_in")]


def typesdemo_scenario(path: Path, fmi: int, kind: str, engine: str = "auto", stop: float = 1.0, **params) -> dict:
    blocks = {"td": {"type": "fmu", "params": {"path": str(path), "kind": kind, **params}}}
    conns = []
    for n in inputs(fmi):
        k = KINDS.get(n, "real")
        p = {"value": A[n], "kind": k} | ({"enum": "Mode"} if k == "enumeration" else {})
        blocks[f"c_{n}"] = {"type": "constant", "params": p}
        conns.append(f"c_{n}.y -> td.{n}")
    return {"name": "td", "time": {"stop": stop, "step": 0.01}, "solver": {"engine": engine}, "blocks": blocks,
            "connections": conns}


def fmpy_inputs(fmi: int) -> np.ndarray:
    dt = [("time", np.float64), ("real_in", np.float64), ("real_discrete_in", np.float64), ("int_in", np.int32),
          ("bool_in", np.bool_), ("enum_in", np.int32)]
    if fmi == 3:
        dt += [("f32_in", np.float32), ("u8_in", np.uint8), ("i64_in", np.int64)]
    return np.array([(t, *(A[n] for n, _ in dt[1:])) for t in (0.0, 1.0)], dtype=dt)


@pytest.mark.parametrize("fmi", [2, 3])
def test_typesdemo_cosimulation_matches_fmpy(fmus, fmi):
    path = fmus[f"typesdemo_fmi{fmi}"]
    res = quadform.run(typesdemo_scenario(path, fmi, "cs"))
    td = res.meta["blocks_info"]["td"]["fmu_strings"]
    assert td == {"label_out": {"initial": "quadform", "final": "quadform"}}
    outs = ["real_out", "int_out", "bool_out", "enum_out", "x"] + (["f32_out", "u8_out", "i64_out"] if fmi == 3 else [])
    ref = simulate_fmu(str(path), fmi_type="CoSimulation", stop_time=1.0, output_interval=0.01, input=fmpy_inputs(fmi),
                       output=outs)
    assert np.allclose(res.t, ref["time"], rtol=0, atol=1e-12)
    for n in outs:
        # the same FMU makes the same doSteps with the same inputs in both hosts: the discrete
        # outputs are exact; x (RK4 inside the FMU) agrees to rounding of the step times (1e-12)
        got, want = res[f"td.{n}"], ref[n].astype(np.float64)
        assert np.allclose(got, want, rtol=0, atol=1e-12 if n == "x" else 0.0), n
    assert res.info("td.int_out").port.kind == "integer" and res.info("td.bool_out").port.kind == "boolean"
    assert res.info("td.enum_out").port.enum == "Mode"
    assert np.all(res["td.int_out"] == 6) and np.all(res["td.bool_out"] == 1.0) and np.all(res["td.enum_out"] == 2)
    if fmi == 3:
        assert np.all(res["td.u8_out"] == 0)  # 255 + 1 wraps in UInt8
        assert np.all(res["td.i64_out"] == -2**50 - 1)
        assert np.all(res["td.f32_out"] == np.float64(np.float32(2) * np.float32(1.5)))


@pytest.mark.parametrize("fmi", [2, 3])
def test_typesdemo_model_exchange_compiled_equals_python_and_closed_form(fmus, fmi):
    path = fmus[f"typesdemo_fmi{fmi}"]
    runs = {e: quadform.run(typesdemo_scenario(path, fmi, "me", engine=e, parameters={"x": 0.5, "label": "typed"}))
            for e in ("python", "compiled")}
    py, co = runs["python"], runs["compiled"]
    assert py.meta["engine"] == "python" and co.meta["engine"] == "compiled"
    for p in py.paths():
        assert np.array_equal(py[p], co[p]), p
    # der(x) = real_in = 2 from the start value x(0) = 0.5 set through parameters; RK4 integrates
    # a constant derivative exactly up to rounding of t (1e-12)
    np.testing.assert_allclose(py["td.x"], 0.5 + 2.0 * py.t, rtol=0, atol=1e-12)
    # real_out = real_in + real_discrete_in: the discrete input is set in event mode only (by the
    # engine's event handling, FmuBlock.set_event_inputs); the continuous part follows real_in
    assert np.all(py["td.real_out"] - py["td.real_out"][0] == 0.0) and py["td.real_out"][0] >= 2.0
    if fmi == 3:  # f32_in is a continuous Float32 input: 2 * float32(1.5) in Float32 arithmetic
        assert np.all(py["td.f32_out"] == 3.0)
    assert py.meta["blocks_info"]["td"]["fmu_strings"]["label_out"] == {"initial": "typed", "final": "typed"}


@pytest.mark.parametrize("fmi", [2, 3])
def test_discrete_inputs_are_event_inputs_in_model_exchange(fmus, fmi):
    b = FmuBlock("td", path=str(fmus[f"typesdemo_fmi{fmi}"]), kind="me")
    assert set(b.event_inputs) == {n for n in inputs(fmi) if n not in ("real_in", "f32_in")}
    b.start(0.0)
    try:
        u = tuple(np.array(float(A[q.name])) for q in b.inputs)
        x = np.zeros(1)
        y = dict(zip([q.name for q in b.outputs], b.output(0.0, x, u, b.p)))
        assert float(y["int_out"]) == 0.0  # int_in keeps its start value: not set in continuous time
        fmu = b._fmu
        fmu.enterEventMode()
        assert b.set_event_inputs(u) is True
        assert b.set_event_inputs(u) is False  # unchanged: no second call
        fmu.newDiscreteStates() if fmi == 2 else fmu.updateDiscreteStates()
        fmu.enterContinuousTimeMode()
        b._valid[:] = 0
        y = dict(zip([q.name for q in b.outputs], (np.copy(v) for v in b.output(0.0, x, u, b.p))))
        assert float(y["int_out"]) == 6.0 and float(y["bool_out"]) == 1.0 and float(y["enum_out"]) == 2.0
        assert float(y["real_out"]) == 2.25
    finally:
        b.stop()


def arrays_scenario(path: Path, engine: str, A_: list, B_: list) -> dict:
    return {"name": "arrays", "time": {"stop": 2.0, "step": 1e-3}, "solver": {"engine": engine},
            "blocks": {"u": {"type": "constant", "params": {"value": [1.0, -0.5]}},
                       "sys": {"type": "fmu", "params": {"path": str(path), "parameters": {"A": A_, "B": B_, "x": [0.0, 1.0, 0.0]}}}},
            "connections": ["u.y -> sys.u"]}


def test_arrays_vector_and_matrix_ports(fmus):
    Am = [[-1.0, 0.5, 0.0], [0.0, -2.0, 1.0], [0.2, 0.0, -3.0]]
    Bm = [[1.0, 0.0], [0.0, 1.0], [1.0, -1.0]]
    path = fmus["arrays_fmi3"]
    b = FmuBlock("sys", path=str(path))
    assert {q.name: q.shape for q in b.inputs} == {"u": (2,)}
    assert {q.name: q.shape for q in b.outputs} == {"x": (3,), "y": (3,), "M": (2, 2)}
    runs = {e: quadform.run(arrays_scenario(path, e, Am, Bm)) for e in ("python", "compiled")}
    py, co = runs["python"], runs["compiled"]
    for p in py.paths():
        assert np.array_equal(py[p], co[p]), p
    # closed form: x(t) = expm of the augmented matrix [[A, B u], [0, 0]] applied to (x0, 1);
    # RK4 at 1 ms has a global error ~ (h^4/120)|A|^5 T ~ 1e-12 (|A| <= 3): 1e-10 is ample
    aug = np.zeros((4, 4))
    aug[:3, :3], aug[:3, 3] = Am, np.array(Bm) @ np.array([1.0, -0.5])
    x = np.array([(expm(aug * s) @ np.array([0.0, 1.0, 0.0, 1.0]))[:3] for s in py.t])
    np.testing.assert_allclose(py["sys.y"], x, rtol=0, atol=1e-10)
    M = py["sys.M"]
    assert M.shape == (py.t.size, 2, 2)
    np.testing.assert_array_equal(M[:, 0, 0], py["sys.y"][:, 0])
    np.testing.assert_array_equal(M[:, 1, 0], py["sys.y"][:, 2])
    assert np.all(M[:, 1, 1] == 1.0)  # u1


def tunable_closed_form(t: np.ndarray, x0: float, k: np.ndarray, b: float, ts: float) -> np.ndarray:
    """x' = -k x + b with k = k0 before ts, k1 after (x continuous at ts)."""
    k0, k1 = k
    xa = b / k0 + (x0 - b / k0) * np.exp(-k0 * np.minimum(t, ts))
    xs = b / k0 + (x0 - b / k0) * np.exp(-k0 * ts)
    return np.where(t <= ts, xa, b / k1 + (xs - b / k1) * np.exp(-k1 * (t - ts)))


class KStep(Block):
    """k = 1 before t = 1 s, 3 from then on [1/s]."""

    type_name = "k_step"

    def setup(self, p) -> None:
        self.add_output("k", (), "1/s", depends=())

    def output(self, t, x, u, p):
        return (1.0 if t < 1.0 - 1e-9 else 3.0,)


@pytest.mark.parametrize("fmi", [2, 3])
def test_tunable_parameter_as_input_port_in_cosimulation(fmus, fmi):
    path = fmus[f"tunable_fmi{fmi}"]
    d = Diagram("tunable")
    d.add(KStep("k"))
    b = d.add(FmuBlock("sys", path=str(path), kind="cs", parameters={"b": 0.5, "x": 2.0},
                       port_map={"inputs": {"k": "k"}, "outputs": {"x": "x"}}))
    assert b.event_inputs == ("k",) and b.inputs[0].unit == "1/s"
    d.connect("k.k", "sys.k")
    res = Simulator(d.build(), SolverOptions(t_stop=2.0, dt=1e-3)).run()
    # k is set before each doStep: 1 on [0, 1), 3 from the step that starts at t = 1; x(0) = 2 set
    # through parameters. The FMU's RK4 at 1 ms: error ~ T h^4 k^5 / 120 ~ 1e-12 -> atol 1e-9
    want = tunable_closed_form(res.t, 2.0, np.array([1.0, 3.0]), 0.5, 1.0)
    np.testing.assert_allclose(res["sys.x"], want, rtol=0, atol=1e-9)


# -- errors: one located line each -----------------------------------------------------------------
def one_line(exc_type, match: str, fn, *a, **kw) -> str:
    with pytest.raises(exc_type) as info:
        fn(*a, **kw)
    msg = str(info.value)
    assert "\n" not in msg, msg
    assert re.search(match, msg), msg
    return msg


@pytest.mark.parametrize("fmi", [2, 3])
def test_type_errors_at_setup(fmus, fmi):
    path = str(fmus[f"typesdemo_fmi{fmi}"])
    msg = one_line(QuadformError, r"port_map\.outputs\.l: typesdemo_fmi\d\.fmu variable 'label_out' is a String, which "
                   r"cannot be a port.*fmu_strings", FmuBlock, "td", path=path, port_map={"outputs": {"l": "label_out"}})
    assert "block 'td'" in msg
    one_line(ParamError, r"parameters\.enum_in: 7 is not the value of an item of enumeration Mode \(Off=1, Slow=2, Fast=3\)",
             FmuBlock, "td", path=path, port_map={"inputs": {}}, parameters={"enum_in": 7})
    one_line(ParamError, r"parameters\.enum_in: 'Medium' is not an item of enumeration Mode", FmuBlock, "td", path=path,
             port_map={"inputs": {}}, parameters={"enum_in": "Medium"})
    one_line(ParamError, r"parameters\.int_in: expects an integer \(type Int(eger|32)\), got 1\.5", FmuBlock, "td", path=path,
             port_map={"inputs": {}}, parameters={"int_in": 1.5})
    one_line(ParamError, r"parameters\.bool_in: expects true or false \(type Boolean\), got 1", FmuBlock, "td", path=path,
             port_map={"inputs": {}}, parameters={"bool_in": 1})
    one_line(ParamError, r"parameters\.label: expects a string \(type String\), got 3", FmuBlock, "td", path=path,
             parameters={"label": 3})
    one_line(QuadformError, r"parameters\.time: .* cannot be set before initialisation: it is the independent variable",
             FmuBlock, "td", path=path, parameters={"time": 1.0})
    one_line(QuadformError, r"'real_out' \(output, continuous\) cannot be set before initialisation: its initial is 'calculated'",
             FmuBlock, "td", path=path, parameters={"real_out": 1.0})
    one_line(QuadformError, r"vector port mixes value kinds in typesdemo_fmi\d\.fmu: int_in \(Int(eger|32)\), bool_in \(Boolean\)",
             FmuBlock, "td", path=path, port_map={"inputs": {"v": ["int_in", "bool_in"]}})
    b = FmuBlock("td", path=path, port_map={"inputs": {"e": "enum_in"}, "outputs": {}}, parameters={"label": "x", "int_in": 4})
    assert (b.inputs[0].kind, b.inputs[0].enum) == ("enumeration", "Mode")
    assert FmuBlock("td", path=path, port_map={"inputs": {}}, parameters={"enum_in": "Fast"})._param_values[-1][1] == [3]


def test_constant_and_calculated_parameter_cannot_be_set(fmus, tmp_path):
    def edit(name, data):
        if name == "modelDescription.xml":
            data = data.replace(b'name="b" valueReference="4" description="constant source" causality="parameter" '
                                b'variability="fixed" initial="exact"',
                                b'name="b" valueReference="4" description="constant source" causality="local" '
                                b'variability="constant" initial="exact"')
            data = data.replace(b'causality="parameter" variability="fixed" initial="exact"><Real start="0"/>',
                                b'causality="calculatedParameter" variability="fixed" initial="calculated"><Real/>')
        return name, data

    path = str(rewrite(fmus["tunable_fmi2"], tmp_path / "t.fmu", edit))
    one_line(QuadformError, r"parameters\.b: t\.fmu variable 'b' \(local, constant\) cannot be set before initialisation: "
             r"it is a constant", FmuBlock, "b", path=path, parameters={"b": 1.0})
    one_line(QuadformError, r"parameters\.offset: .* cannot be set before initialisation: it is a calculatedParameter",
             FmuBlock, "b", path=path, parameters={"offset": 1.0})


def test_array_shape_errors(fmus):
    path = str(fmus["arrays_fmi3"])
    one_line(ParamError, r"block 'sys' \(fmu\): parameters\.A: expects an array of shape \[3, 3\] \(nested lists\), got shape \[2, 2\]",
             FmuBlock, "sys", path=path, parameters={"A": [[1.0, 0.0], [0.0, 1.0]]})
    one_line(ParamError, r"parameters\.x: expects an array of shape \[3\] \(nested lists\), got a scalar", FmuBlock, "sys",
             path=path, parameters={"x": 1.0})
    one_line(QuadformError, r"port_map\.inputs\.v: arrays_fmi3\.fmu variable 'u' is an array of shape \[2\]; map it alone",
             FmuBlock, "sys", path=path, port_map={"inputs": {"v": ["u"]}})
    sc = {"name": "a", "time": {"stop": 0.01, "step": 0.01},
          "blocks": {"c": {"type": "constant", "params": {"value": [1.0, 2.0, 3.0]}}, "sys": {"type": "fmu", "params": {"path": path}}},
          "connections": ["c.y -> sys.u"]}
    one_line(ScenarioError, r"shape mismatch: c\.y is vector\[3\] in 1 but sys\.u expects vector\[2\] in 1", quadform.load_scenario, sc)


def test_boolean_wired_to_real_port_is_a_build_error(fmus):
    path = str(fmus["typesdemo_fmi2"])
    sc = typesdemo_scenario(path, 2, "cs")
    sc["blocks"]["t2"] = {"type": "fmu", "params": {"path": path, "kind": "cs", "port_map": {"inputs": {"real_in": "real_in"}}}}
    sc["connections"].append("td.bool_out -> t2.real_in")
    one_line(ScenarioError, r"kind mismatch: td\.bool_out is boolean but t2\.real_in expects real; convert explicitly with a "
             r"block \{type: convert, params: \{to: real\}\}", quadform.load_scenario, sc)
    sc["blocks"]["conv"] = {"type": "convert", "params": {"to": "real"}}
    sc["connections"][-1] = "td.bool_out -> conv.u"
    sc["connections"].append("conv.y -> t2.real_in")
    res = quadform.run(sc)
    assert np.all(res["t2.real_out"][1:] == 1.0)  # not False = 1, through the convert block, one step later (CS)


@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_values_that_do_not_fit_fail_at_run_time(fmus, engine):
    path = str(fmus["typesdemo_fmi3"])
    # an Int64 output beyond 2^53 is not exact in float64: i64_out = i64_in - 1 with i64_in = 2^60
    # set as a parameter (parameters take the whole Int64 range)
    sc = {"name": "big", "time": {"stop": 0.1, "step": 0.01}, "solver": {"engine": engine},
          "blocks": {"td": {"type": "fmu", "params": {"path": path, "port_map": {"inputs": {}, "outputs": {"i": "i64_out"}},
                                                      "parameters": {"i64_in": 2**60}}}}}
    one_line(SimulationError, r"output i \(i64_out\) is 1152921504606846975, beyond 2\^53: not exact as a float64 signal",
             quadform.run, sc)
    # a UInt8 input of 300 does not fit: the FMU is not called, the error names the port
    sc = {"name": "u8", "time": {"stop": 0.1, "step": 0.01}, "solver": {"engine": engine},
          "blocks": {"c": {"type": "constant", "params": {"value": 300.0}},
                     "td": {"type": "fmu", "params": {"path": path, "port_map": {"inputs": {"f": "f32_in"}, "outputs": {"y": "f32_out"}}}},
                     "c8": {"type": "constant", "params": {"value": 300, "kind": "integer"}},
                     "t8": {"type": "fmu", "params": {"path": path, "kind": "cs",
                                                      "port_map": {"inputs": {"u8": "u8_in"}, "outputs": {"y": "u8_out"}}}}},
          "connections": ["c.y -> td.f", "c8.y -> t8.u8"]}
    if engine == "compiled":
        sc["solver"]["engine"] = "auto"  # a CS block runs in the Python path
    one_line(SimulationError, r"input u8 \(u8_in\) is 300\.0; fmi3SetUInt8 needs a whole number in \[0, 255\] \(use a convert block\)",
             quadform.run, sc)


def test_array_dimension_from_a_structural_parameter(fmus, tmp_path):
    """A <Dimension valueReference=..> takes the structural parameter's value: its start, or what
    ``parameters`` sets (the C model has fixed sizes: only the default is instantiated)."""
    def edit(name, data):
        if name == "modelDescription.xml":
            data = data.replace(b'start="0 0">\n      <Dimension start="2"/>', b'start="0 0">\n      <Dimension valueReference="99"/>')
            data = data.replace(b'<Float64 name="u"', b'<UInt64 name="nu" valueReference="99" causality="structuralParameter" '
                                b'variability="fixed" start="2"/>\n    <Float64 name="u"')
        return name, data

    path = rewrite(fmus["arrays_fmi3"], tmp_path / "s.fmu", edit)
    b = FmuBlock("s", path=str(path))
    assert [(q.name, q.shape) for q in b.inputs] == [("u", (2,))]
    md = b.fmu_file.md
    u = next(v for v in md.modelVariables if v.name == "u")
    by_vr = {v.valueReference: v for v in md.modelVariables}
    assert V.shape_of(u, {}, by_vr) == (2,) and V.shape_of(u, {"nu": 5}, by_vr) == (5,)

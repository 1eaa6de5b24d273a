"""The ``lti`` block: python-control systems (ss, tf, nlsys) and YAML matrices as blocks."""
from __future__ import annotations

import control
import numpy as np
import pytest

import quadform
from tests.support.cli import one_error_line
from tests.support.cli import quadform as quadform_cli

LAG = control.ss([[-2.0]], [[2.0]], [[1.0]], [[0.0]])        # y' = 2 (u - y): y = 1 - exp(-2 t) for u = 1
LAG_TF = control.tf([2.0], [1.0, 2.0])
ACCUMULATOR = control.ss([[1.0]], [[0.1]], [[1.0]], [[0.0]], 0.1)   # x[k+1] = x[k] + 0.1 u, every 0.1 s
NONLINEAR = control.nlsys(lambda t, x, u, params: -params["a"] * x + u, lambda t, x, u, params: 2 * x,
                          states=1, inputs=1, outputs=1, params={"a": 2.0})   # y = 2 x, x' = -2 x + u
NOT_A_SYSTEM = 3.0


def scenario(sys_params: str, u: str = "[1.0]", stop: float = 1.0, engine: str = "auto") -> str:
    return f"""
name: lti_case
time: {{stop: {stop}, step: 0.001}}
solver: {{engine: {engine}}}
blocks:
  src: {{type: constant, params: {{value: {u}}}}}
  sys: {{type: lti, params: {sys_params}}}
connections: [src.y -> sys.u]
log: {{every: 0.01}}
"""


@pytest.mark.parametrize("params", [
    "{A: [[-2]], B: [[2]], C: [[1]]}",
    "{num: [2], den: [1, 2]}",
    "{system: 'tests.analysis.test_lti:LAG'}",
    "{system: 'tests.analysis.test_lti:LAG_TF'}",
    "{system: 'tests.analysis.test_lti:NONLINEAR'}",
], ids=["matrices", "num_den", "ss", "tf", "nlsys"])
def test_first_order_lag_step_response(params):
    """Every spelling of y' = 2 (u - y) gives 1 - exp(-2 t) (RK4, h = 1 ms: error ~1e-13)."""
    res = quadform.run(scenario(params))
    y = res["sys.y"][:, 0]
    assert np.abs(y - (1 - np.exp(-2 * res.t))).max() < 1e-9


def test_compiled_and_python_paths_agree_bit_for_bit():
    a = quadform.run(scenario("{A: [[-2, 1], [0, -3]], B: [[1], [2]], C: [[1, 1]], D: [[0.5]]}", engine="compiled"))
    b = quadform.run(scenario("{A: [[-2, 1], [0, -3]], B: [[1], [2]], C: [[1, 1]], D: [[0.5]]}", engine="python"))
    assert a.meta["engine"] == "compiled" and b.meta["engine"] == "python"
    assert np.array_equal(a["sys.y"], b["sys.y"])


def test_discrete_system_runs_at_its_dt():
    """x[k+1] = x[k] + 0.1 u with dt = 0.1 s: y steps by 0.1 every 0.1 s, held in between."""
    res = quadform.run(scenario("{system: 'tests.analysis.test_lti:ACCUMULATOR'}", stop=1.0))
    y, t = res["sys.y"][:, 0], res.t
    assert set(np.round(np.diff(y), 12)) <= {0.0, 0.1}
    steps = t[1:][np.round(np.diff(y), 12) == 0.1]
    assert np.allclose(np.round(steps / 0.1), steps / 0.1, atol=1e-6)   # only at multiples of dt
    assert y[-1] == pytest.approx(0.1 * len(steps))
    assert len(steps) >= 9


def test_gain_with_offsets_and_named_ports():
    """y = D (u - u0) + y0 split over named ports with their own units."""
    sc = quadform.load_scenario("""
name: lti_ports
time: {stop: 0.01, step: 0.001}
blocks:
  a: {type: constant, params: {value: 4.0, unit: m}}
  b: {type: constant, params: {value: [1.0, 2.0], unit: m/s}}
  k:
    type: lti
    params:
      D: [[2, 0, 0], [0, 1, 1]]
      u0: [1, 0, 0]
      y0: [3, -1]
      inputs: {p: [0, m], v: [2, m/s]}
      outputs: {F: [0, N], tau: [1, N*m]}
connections: [a.y -> k.p, b.y -> k.v]
""")
    k = dict(sc.built.blocks)["k"]
    assert [(q.name, q.shape, q.unit) for q in k.inputs] == [("p", (), "m"), ("v", (2,), "m/s")]
    assert [(q.name, q.shape, q.unit) for q in k.outputs] == [("F", (), "N"), ("tau", (1,), "N*m")]
    res = quadform.run(sc)
    assert res["k.F"][-1] == pytest.approx(2 * (4 - 1) + 3)
    assert res["k.tau"][-1, 0] == pytest.approx(1 + 2 - 1)


@pytest.mark.parametrize("params, expected", [
    ("{system: 'no_such_module_xyz:S'}", "block 'sys' (lti): parameter 'system': cannot import module 'no_such_module_xyz'"),
    ("{system: 'tests.analysis.test_lti:NOT_A_SYSTEM'}", "is a float; expected a control.StateSpace, TransferFunction or NonlinearIOSystem"),
    ("{system: 'tests.analysis.test_lti:LAG', A: [[1]]}", "give either 'system' or A, not both"),
    ("{A: [[-2]], B: [[2, 1]], C: [[1]], D: [[0]]}", "inconsistent shapes A (1, 1), B (1, 2), C (1, 1), D (1, 1)"),
    ("{A: [[-2]], B: [[2]]}", "give 'system', or A, B and C"),
    ("{num: [1]}", "a transfer function needs both 'num' and 'den'"),
    ("{D: [[1]], outputs: {F: [2, N]}}", "parameter 'outputs': the ports have 2 entries in all, the system has 1"),
    ("{D: [[1]], inputs: {u: [one, m]}}", "parameter 'inputs': port 'u' expects [size, unit]"),
    ("{D: [[1]], u0: [1, 2]}", "parameter 'u0' expects 1 numbers, got 2"),
], ids=["no_module", "not_a_system", "both", "shapes", "missing_C", "num_only", "ports_sum", "port_spec", "u0_size"])
def test_bad_parameters_are_one_line_exit_2(tmp_path, params, expected):
    f = tmp_path / "bad.yaml"
    f.write_text(scenario(params))
    proc = quadform_cli(["validate", f])
    assert proc.returncode == 2
    line = one_error_line(proc)
    assert expected in line and "bad.yaml:" in line

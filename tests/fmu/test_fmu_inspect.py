"""``quadform fmu inspect`` prints a block that pastes into a scenario and runs as printed, for
every FMU the build makes. The loader rejects unconnected inputs (``unconnected input: ...``), so
inspect also prints a ``constant`` source per input port at its start value; the test pastes
both into a scenario file with a short ``time:`` and runs it."""
from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import quadform
from quadform.errors import ScenarioError, SimulationError
from quadform.fmu.build import MODELS, build_fmus, fmi_versions
from quadform.fmu.inspect import inspect_text, scenario_yaml

NAMES = [f"{m}_fmi{v}" for m in MODELS for v in fmi_versions(m)]


@pytest.fixture(scope="module")
def fmus() -> dict[str, Path]:
    return {p.stem: p for p in build_fmus()}


def pasted_scenario(text: str, stop: float) -> str:
    """A scenario made of inspect's printed sections, pasted as they are."""
    block = text.split("suggested block", 1)[1].split("\n", 1)[1].split("\n\n", 1)[0]
    out = f"name: pasted\ntime: {{stop: {stop}, step: 0.001}}\nsolver: {{engine: python}}\nblocks:\n{block}\n"
    if "sources for its inputs" in text:
        src = textwrap.dedent(text.split("sources for its inputs", 1)[1].split("\n", 1)[1])
        blocks, conns = src.split("connections:\n", 1)
        out += blocks.split("blocks:\n", 1)[1] + "connections:\n" + conns
    return out


def sensible(name: str, r: quadform.Result) -> None:
    """A check per model of what its outputs must show with every input at its start value."""
    model = name.rsplit("_", 1)[0]
    t = r.t
    if model == "quadrotor":
        # F = 0 saturates to F_min = 20 N against m g (m = 4.34 kg, g = 9.8), level attitude: a fall with
        # a = F_min/m - g; RK4 integrates the quadratic exactly (rounding only: 1e-9)
        np.testing.assert_allclose(r["fmu.z"], 0.5 * (20.0 / 4.34 - 9.8) * t**2, rtol=0, atol=1e-9)
    elif model == "pointmass":
        assert r["fmu.body_r_0"][-1, 2] < -0.1 and abs(r["fmu.body_r_0"][-1, 0]) < 1e-12  # it falls, straight
    elif model == "bouncingball":
        h = r["fmu.h"]
        assert h[0] == 1.0 and h[-1] < 1.0
    elif model == "stair":
        assert r["fmu.counter"][0] >= 0 and r.info("fmu.counter").port.kind == "integer"
    elif model == "typesdemo":
        assert np.all(r["fmu.int_out"] == 0) and np.all(r["fmu.bool_out"] == 1.0) and np.all(r["fmu.enum_out"] == 1)
    elif model == "arrays":
        assert r["fmu.M"].shape == (t.size, 2, 2) and r["fmu.y"][0].tolist() == [1.0, 0.0, 0.0]
        np.testing.assert_allclose(r["fmu.y"][-1, 0], np.exp(-t[-1]), rtol=1e-9)  # x1' = -x1 + x2, x2 = x3 = 0
    elif model == "tunable":
        np.testing.assert_allclose(r["fmu.y"], np.exp(-t), rtol=0, atol=1e-10)  # k = 1, b = 0, x(0) = 1; RK4 at 1 ms
    for p in r.paths():
        assert np.all(np.isfinite(r[p])), p


@pytest.mark.parametrize("name", NAMES)
def test_pasted_block_runs_as_printed(fmus, name, tmp_path):
    text = inspect_text(fmus[name])
    assert "type: fmu" in text and "    params:" in text  # path, kind, port_map go under params:
    scenario = tmp_path / "pasted.yaml"
    scenario.write_text(pasted_scenario(text, 0.5))
    try:
        r = quadform.run(scenario)
    except SimulationError as e:  # stopper: the FMU asks to stop at t = 1.5 s
        assert name.startswith("stopper") and "terminate" in str(e) or "Discard" in str(e), e
        return
    assert r.t[-1] == pytest.approx(0.5)
    sensible(name, r)


@pytest.mark.parametrize("name", ["quadrotor_fmi2", "typesdemo_fmi3", "arrays_fmi3"])
def test_inspect_scenario_runs_with_quadform_run(fmus, name, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "quadform.cli", "fmu", "inspect", "--scenario", str(fmus[name])],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (tmp_path / "s.yaml").write_text(proc.stdout)
    assert proc.stdout == scenario_yaml(fmus[name])
    proc = subprocess.run([sys.executable, "-m", "quadform.cli", "run", "s.yaml", "--set", "time.stop=0.2",
                           "--set", "solver.engine=python", "--summary", "sum.json"],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "t_end = 0.2 s" in proc.stdout


def test_inspect_lists_types_flags_and_dimensions(fmus):
    text = inspect_text(fmus["typesdemo_fmi3"])
    rows = {ln.split()[0]: ln.split() for ln in text.split("variables:", 1)[1].split("\n\n", 1)[0].splitlines()[2:]}
    assert rows["enum_in"][1:6] == ["input", "discrete", "exact", "Enumeration", "Mode"]
    assert "discrete-input" in rows["int_in"] and "no-port" in rows["label"] and "state" in rows["x"]
    assert "event indicators: 0" in text
    assert "enum_in: enum_in  # scalar enumeration Mode in 1 (discrete input: set in event mode)" in text
    assert "kind: enumeration, enum: Mode" in text
    text = inspect_text(fmus["arrays_fmi3"])
    rows = {ln.split()[0]: ln.split() for ln in text.split("variables:", 1)[1].split("\n\n", 1)[0].splitlines()[2:]}
    assert rows["A"][6] == "3x3" and rows["u"][6] == "2"
    assert "M: M  # matrix[2x2] in 1" in text
    assert "tunable parameters, which may be mapped as input ports too: k" in inspect_text(fmus["tunable_fmi2"])


def test_unconnected_input_is_rejected(fmus, tmp_path):
    """Why inspect prints sources: a block pasted without them does not load."""
    text = inspect_text(fmus["quadrotor_fmi2"])
    block = text.split("suggested block", 1)[1].split("\n", 1)[1].split("\n\n", 1)[0]
    sc = tmp_path / "open.yaml"
    sc.write_text(f"name: open\ntime: {{stop: 0.1, step: 0.01}}\nblocks:\n{block}\n")
    with pytest.raises(ScenarioError, match=r"unconnected inputs: fmu\.F, fmu\.tau, fmu\.d, fmu\.tau_d"):
        quadform.load_scenario(sc)

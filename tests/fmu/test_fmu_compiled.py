"""Model Exchange FMUs in the compiled path: the generated RK4 loop calls the FMU's C functions
directly (quadform.fmu.kernel via quadform.ccall). The calls are the ones the Python path makes
through fmpy, with the same arguments, so the two paths must give the same bits; a failing FMI
call must give the Python path's error (FMU, call, time, the FMU's own message) and result."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import quadform
from quadform import Diagram, Simulator, SolverOptions
from quadform.errors import SimulationError
from quadform.fmu.block import FmuBlock
from quadform.fmu.build import build_fmus
from quadform.stdblocks import Constant
from tests.support.paths import ROOT

SCEN, SCEN_FMU = ROOT / "scenarios/paper_iv_a.yaml", ROOT / "scenarios/paper_iv_a_fmu.yaml"

PM_PORTS = {"inputs": {"thrust": "thrust_in"},
            "outputs": {"r": ["body.r_0[1]", "body.r_0[2]", "body.r_0[3]"], "a": ["body.a_0[3]"]}}


@pytest.fixture(scope="module")
def fmus() -> dict[str, Path]:
    return {p.stem: p for p in build_fmus(models=["quadrotor", "pointmass"])}


def run(d: Diagram, engine: str, t_stop: float = 1.0):
    return Simulator(d.build(), SolverOptions(t_stop=t_stop, dt=1e-3, engine=engine)).run()


def same_bits(a, b) -> None:
    assert np.array_equal(a.t, b.t)
    assert a.paths() == b.paths()
    for name in a.paths():
        assert np.array_equal(a[name], b[name], equal_nan=True), name


def iv_a_fmu(fmu: Path, tmp_path: Path, *overrides: str):
    """Section IV-A (scenarios/paper_iv_a_fmu.yaml) on 1 s with this FMU as the followers' plants."""
    return quadform.load_scenario(SCEN_FMU, [f"f*.plant.path={fmu}", "time.stop=1.0", *overrides])


@pytest.mark.parametrize("fmi", [2, 3])
def test_compiled_fmu_run_equals_the_python_path_bit_for_bit(fmus, fmi, tmp_path):
    """Section IV-A: two FMU instances in a loop (inputs change at every stage)."""
    c = iv_a_fmu(fmus[f"quadrotor_fmi{fmi}"], tmp_path, "solver.engine=compiled").simulator().run()
    p = iv_a_fmu(fmus[f"quadrotor_fmi{fmi}"], tmp_path, "solver.engine=python").simulator().run()
    assert c.meta["engine"] == "compiled" and p.meta["engine"] == "python"
    same_bits(c, p)
    # and the FMU still reproduces the native plant (same RK4, the same arithmetic in C)
    n = quadform.load_scenario(SCEN, ["time.stop=1.0"]).simulator().run()
    for path in ("f1.plant.p", "f1.plant.q", "f2.plant.v", "f2.plant.dq", "f1.ctrl.tau"):
        assert np.max(np.abs(c[path] - n[path])) < 1e-9, path


def test_repeated_runs_rebind_the_fmu(fmus, tmp_path):
    """The second run of a simulator re-instantiates the FMUs (new addresses in the kernels'
    handles, the same compiled function) and must repeat the first exactly."""
    sim = iv_a_fmu(fmus["quadrotor_fmi2"], tmp_path, "time.stop=0.3").simulator()
    first, second = sim.run(), sim.run()
    assert first.meta["engine"] == second.meta["engine"] == "compiled"
    same_bits(first, second)


def point_mass(path: Path, fail_at: float) -> Diagram:
    d = Diagram("pm_loop")
    d.add(Constant("thrust", value=20.0, unit="N"))
    d.add(FmuBlock("pm", path=str(path), kind="me", port_map=PM_PORTS, parameters={"fail_at_time": fail_at}))
    d.connect("thrust.y", "pm.thrust")
    return d


@pytest.mark.parametrize("fmi", [2, 3])
def test_direct_feedthrough_output_in_the_compiled_path(fmus, fmi):
    """body.a_0 depends on the input: the kernel sets the inputs before reading the outputs."""
    d = point_mass(fmus[f"pointmass_fmi{fmi}"], fail_at=10.0)
    c, p = run(d, "compiled"), run(d, "python")
    assert c.meta["engine"] == "compiled"
    same_bits(c, p)
    assert np.all(c["pm.a"] != 0.0)  # the thrust reached the FMU before its output was read


@pytest.mark.parametrize("fmi", [2, 3])
def test_failing_fmi_call_in_the_compiled_path_gives_the_python_error(fmus, fmi):
    errors = {}
    for engine in ("compiled", "python"):
        built = point_mass(fmus[f"pointmass_fmi{fmi}"], fail_at=0.5).build()
        with pytest.raises(SimulationError) as info:
            Simulator(built, SolverOptions(t_stop=2.0, dt=1e-3, engine=engine)).run()
        errors[engine] = info.value
        assert built.block("pm")._fmu is None  # stop() freed the instance
        assert not built.block("pm")._handles.any()  # and the kernel can no longer reach it
    c, p = errors["compiled"], errors["python"]
    assert str(c) == str(p)
    assert re.search(rf"pointmass_fmi{fmi}\.fmu.*fmi{fmi}Get\w+ returned fmi{fmi}Error", str(c)), str(c)
    assert "fail_at_time exceeded" in str(c)
    assert c.t == p.t and 0.5 <= c.t <= 0.5011
    same_bits(c.result, p.result)  # the run up to the failure is kept, the same rows


def test_co_simulation_fmu_runs_in_the_compiled_path(fmus):
    """A CS FMU has a kernel (doStep by address; tests/fmu/test_fmu_cosim.py compares the bits)."""
    d = Diagram("cs")
    d.add(Constant("thrust", value=20.0, unit="N"))
    d.add(FmuBlock("pm", path=str(fmus["pointmass_fmi2"]), kind="cs", port_map=PM_PORTS))
    d.connect("thrust.y", "pm.thrust")
    r = run(d, "auto", t_stop=0.1)
    assert r.meta["engine"] == "compiled" and "engine_reason" not in r.meta

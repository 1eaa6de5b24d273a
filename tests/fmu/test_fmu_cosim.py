"""Co-Simulation FMUs in the compiled path, and a CS FMU that asks to terminate the run.

The compiled loop calls fmiXDoStep by address where the Python path calls ``do_step`` (after the
stage-0 derivatives) and reads the outputs at the hits: the two engines must give the same bits.
The ``stopper`` test model (fmus/testmodels/stopper: x' = 1, parameter t_stop) stops inside the
doStep that would pass t_stop and asks to terminate (FMI 2: fmi2Discard + fmi2Terminated;
FMI 3: terminateSimulation): the run ends cleanly there, on both engines, like fmpy.simulate_fmu.
"""
from __future__ import annotations

import logging
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import quadform
from quadform import Diagram, Simulator, SolverOptions
from quadform.errors import SimulationError
from quadform.fmu.block import FmuBlock
from quadform.fmu.build import build_fmus
from quadform.mcaplog.reader import read_mcap
from quadform.stdblocks import Constant
from tests.support.paths import ROOT

SCEN_FMU = ROOT / "scenarios/paper_iv_a_fmu.yaml"
PM_PORTS = {"inputs": {"thrust": "thrust_in"},
            "outputs": {"r": ["body.r_0[1]", "body.r_0[2]", "body.r_0[3]"], "a": ["body.a_0[3]"]}}
ENGINES = ("python", "compiled")


@pytest.fixture(scope="module")
def fmus() -> dict[str, Path]:
    return {p.stem: p for p in build_fmus(models=["quadrotor", "pointmass", "stopper"])}


def run(d: Diagram, engine: str, t_stop: float = 1.0, dt: float = 1e-3):
    return Simulator(d.build(), SolverOptions(t_stop=t_stop, dt=dt, engine=engine)).run()


def same_bits(a, b) -> None:
    assert np.array_equal(a.t, b.t)
    assert a.paths() == b.paths()
    for name in a.paths():
        assert np.array_equal(a[name], b[name], equal_nan=True), name


def point_mass(path: Path, step: float | None = None, **parameters) -> Diagram:
    d = Diagram("pm")
    d.add(Constant("thrust", value=20.0, unit="N"))
    extra = {"step": step} if step is not None else {}
    d.add(FmuBlock("pm", path=str(path), kind="cs", port_map=PM_PORTS, parameters=parameters or None, **extra))
    d.connect("thrust.y", "pm.thrust")
    return d


def stopper(path: Path, step: float | None = None, t_stop: float | None = None) -> Diagram:
    d = Diagram("stopper")
    extra = {"step": step} if step is not None else {}
    d.add(FmuBlock("stop", path=str(path), kind="cs", parameters={"t_stop": t_stop} if t_stop else None, **extra))
    return d


# -- compiled == Python ------------------------------------------------------------------------
@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("step", [None, 5e-3])
def test_compiled_cs_run_equals_the_python_path_bit_for_bit(fmus, fmi, step):
    """A small diagram; with step = 5 ms the FMU is stepped every 5th engine step (held between)."""
    runs = {e: run(point_mass(fmus[f"pointmass_fmi{fmi}"], step), e) for e in ENGINES}
    assert runs["compiled"].meta["engine"] == "compiled" and runs["python"].meta["engine"] == "python"
    same_bits(runs["compiled"], runs["python"])
    r = runs["compiled"]["pm.r"][:, 2]
    assert np.all(np.diff(r) >= 0) and r[-1] > 1.0  # it does move (thrust 20 N up)


def test_iv_a_with_cs_airframes_compiled_equals_python_and_stays_near_model_exchange(fmus):
    """Section IV-A with both followers' airframes as CS FMUs (two instances in a loop)."""
    fmu = fmus["quadrotor_fmi2"]

    def iv_a(kind: str, engine: str, dt: float = 1e-3):
        sc = quadform.load_scenario(SCEN_FMU, [f"f*.plant.path={fmu}", f"f*.plant.kind={kind}", "time.stop=0.5",
                                               f"time.step={dt}", f"solver.engine={engine}"])
        return sc.simulator().run()

    c, p = iv_a("cs", "compiled"), iv_a("cs", "python")
    assert c.meta["engine"] == "compiled" and p.meta["engine"] == "python"
    same_bits(c, p)
    # CS holds the controller's output over each step (zero-order hold) where ME lets the engine's
    # RK4 see it change within the step: a first-order, O(h), gap. So it must halve when the step
    # halves (ratio 2; measured 2.00-2.03 for h = 1 ms -> 0.5 ms -> 0.25 ms over 0.5 s, hence the
    # band [1.8, 2.2]); a wiring or timing error (an input one step late, a missed step) would
    # leave a gap that does not shrink like that. The gap at 1 ms is a few mm (the high-gain
    # controller amplifies the hold); 1e-2 (m, rad, m/s) bounds it with a factor 2 to spare.
    paths = ("f1.plant.p", "f2.plant.p", "f1.plant.q", "f2.plant.v")
    me = iv_a("me", "compiled")
    diff = {q: np.max(np.abs(c[q] - me[q])) for q in paths}
    assert all(0 < v < 1e-2 for v in diff.values()), diff
    c2, me2 = iv_a("cs", "compiled", 5e-4), iv_a("me", "compiled", 5e-4)
    for q in paths:
        ratio = diff[q] / np.max(np.abs(c2[q] - me2[q]))
        assert 1.8 < ratio < 2.2, (q, ratio)


# -- terminate requests ------------------------------------------------------------------------
@pytest.mark.parametrize("fmi", [2, 3])
def test_stopper_ends_the_run_cleanly_at_t_stop_on_both_engines_like_fmpy(fmus, fmi):
    import fmpy

    path = fmus[f"stopper_fmi{fmi}"]
    runs = {e: run(stopper(path), e, t_stop=3.0) for e in ENGINES}
    same_bits(runs["compiled"], runs["python"])
    for r in runs.values():
        m = r.meta
        assert m["outcome"] == "terminated" and m["terminated_by"] == "stop", m
        assert m["t_end"] == 1.5 and m["terminate_time"] == 1.5
        assert f"fmi{fmi}DoStep asked to terminate" in m["terminate_reason"]
        assert r.error is None and r.t[-1] == 1.5 and r.t.size == 1501
        assert r.summary["outcome"] == "terminated"
    # fmpy: the same FMU stepped on the same 1 ms grid; it stops at lastSuccessfulTime and records
    # that point twice (the regular sample and the forced one). x' = 1 is integrated exactly by the
    # FMU (x += step); fmpy's steps are differences of grid times, ours the constant 1 ms, so the
    # sums differ by rounding only: <= n eps t = 1500 * 2.2e-16 * 1.5 s ~ 5e-13; 1e-12 allowed.
    ref = fmpy.simulate_fmu(str(path), fmi_type="CoSimulation", stop_time=3.0, output_interval=1e-3,
                            early_return_allowed=True)
    t_ref, keep = np.unique(ref["time"], return_index=True)
    r = runs["compiled"]
    assert t_ref[-1] == 1.5 and np.allclose(r.t, t_ref, rtol=0, atol=1e-12)
    assert np.allclose(r["stop.x"], ref["x"][keep], rtol=0, atol=1e-12)
    assert np.allclose(r["stop.x"], r.t, rtol=0, atol=1e-12)  # x(t) = t


@pytest.mark.parametrize("fmi", [2, 3])
def test_stop_inside_a_communication_step_ends_at_the_last_grid_point_before_it(fmus, fmi):
    """t_stop = 1.5005 s lies inside the engine step from 1.5 s: the run ends at 1.5 s, logged."""
    runs = {e: run(stopper(fmus[f"stopper_fmi{fmi}"], t_stop=1.5005), e, t_stop=3.0) for e in ENGINES}
    same_bits(runs["compiled"], runs["python"])
    for r in runs.values():
        assert r.meta["outcome"] == "terminated" and r.meta["t_end"] == 1.5 and r.t[-1] == 1.5
        assert r.meta["terminate_time"] == pytest.approx(1.5005, abs=1e-12)


@pytest.mark.parametrize("fmi", [2, 3])
def test_stop_inside_a_long_communication_step_runs_on_to_the_stop_time(fmus, fmi):
    """Communication step 10 ms, t_stop = 1.505 s: the doStep from 1.5 s stops at 1.505 s; the
    engine runs its 1 ms steps on to 1.505 s (the FMU's outputs held) and ends there."""
    runs = {e: run(stopper(fmus[f"stopper_fmi{fmi}"], step=0.01, t_stop=1.505), e, t_stop=3.0) for e in ENGINES}
    same_bits(runs["compiled"], runs["python"])
    for r in runs.values():
        assert r.meta["outcome"] == "terminated" and r.t[-1] == pytest.approx(1.505, abs=1e-12)
        assert r.t.size == 1506
        assert np.all(r["stop.x"][-6:] == r["stop.x"][-6])  # held since the hit at 1.5 s
        assert r["stop.x"][-6] == pytest.approx(1.5, abs=1e-12)


def test_cli_run_of_a_terminating_fmu_exits_0_with_a_complete_log(fmus, tmp_path):
    scen = tmp_path / "stop.yaml"
    scen.write_text("name: stopper\ntime: {stop: 3.0, step: 0.001}\n"
                    f"blocks:\n  stop: {{type: fmu, params: {{path: {fmus['stopper_fmi3']}, kind: cs}}}}\n")
    out = tmp_path / "stop.mcap"
    p = subprocess.run([sys.executable, "-m", "quadform.cli", "run", str(scen), "--out", str(out)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "terminated at t = 1.5 s by block 'stop'" in p.stdout
    log = read_mcap(out)  # closed normally: no truncation allowed
    assert log.outcome["status"] == "terminated" and log.outcome["t_last"] == "1.5"
    res = log.result
    assert res.t[-1] == 1.5 and res.t.size == 1501 and res["stop.x"][-1] == pytest.approx(1.5, abs=1e-12)
    assert res.summary["outcome"] == "terminated" and res.summary["t_end"] == 1.5


# -- failures ----------------------------------------------------------------------------------
@pytest.mark.parametrize("fmi", [2, 3])
def test_failing_doStep_gives_the_same_error_on_both_engines_and_is_not_repeated(fmus, fmi, caplog):
    errors = {}
    for e in ENGINES:
        caplog.clear()
        with caplog.at_level(logging.ERROR, logger="quadform.fmu"), pytest.raises(SimulationError) as info:
            run(point_mass(fmus[f"pointmass_fmi{fmi}"], fail_at_time=0.5), e, t_stop=2.0)
        errors[e] = info.value
        # the FMU logs one error per failing doStep: exactly one doStep failed (none repeated)
        failed = [r for r in caplog.records if "fail_at_time exceeded" in r.getMessage()]
        assert len(failed) == 1, [r.getMessage() for r in failed]
    c, p = errors["compiled"], errors["python"]
    assert c.result.meta["engine"] == "compiled"
    assert str(c) == str(p) and c.t == p.t and c.exit_code == p.exit_code == 1
    assert f"fmi{fmi}DoStep returned fmi{fmi}Error" in str(c) and "fail_at_time exceeded" in str(c)
    assert c.result.meta["outcome"] == "failed"
    same_bits(c.result, p.result)

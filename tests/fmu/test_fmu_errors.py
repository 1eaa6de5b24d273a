"""Bad input to the FMU block gives a one-line QuadformError naming the file / variable; an FMU
that fails while running raises SimulationError naming the FMU file, the call and the time."""
from __future__ import annotations

import logging
import re
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from quadform import Diagram, Simulator, SolverOptions
from quadform.errors import ParamError, QuadformError, SimulationError
from quadform.fmu.block import FmuBlock, FmuCoSimBlock
from quadform.fmu.build import build_fmus
from quadform.stdblocks import Constant
from tests.support.fmu import QUADROTOR_PORT_MAP

PM_PORTS = {"inputs": {"thrust": "thrust_in"},
            "outputs": {"r": ["body.r_0[1]", "body.r_0[2]", "body.r_0[3]"]}}


@pytest.fixture(scope="session")
def fmus() -> dict[str, Path]:
    return {p.stem: p for p in build_fmus()}


def one_line_error(exc_type, match: str, **params) -> str:
    with pytest.raises(exc_type) as info:
        FmuBlock("b", **params)
    msg = str(info.value)
    assert "\n" not in msg, msg
    assert re.search(match, msg), msg
    return msg


def rewrite(src: Path, dst: Path, edit) -> Path:
    """Copy an FMU zip, passing each (name, data) through ``edit`` (None drops the member)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            out = edit(item.filename, zin.read(item))
            if out is not None:
                zout.writestr(out[0], out[1])
    return dst


# -- bad input ---------------------------------------------------------------------------------
def test_missing_file(tmp_path):
    one_line_error(QuadformError, r"FMU file not found: .*nope\.fmu", path=str(tmp_path / "nope.fmu"))
    msg = one_line_error(QuadformError, r"not found", path="sub/nope.fmu", base_dir=str(tmp_path))
    assert str(tmp_path / "sub" / "nope.fmu") in msg and "resolved against" in msg


def test_relative_path_resolves_against_base_dir(fmus, tmp_path):
    (tmp_path / "models").mkdir()
    shutil.copy(fmus["quadrotor_fmi2"], tmp_path / "models" / "q.fmu")
    b = FmuBlock("b", path="models/q.fmu", base_dir=str(tmp_path), port_map=QUADROTOR_PORT_MAP)
    assert b.fmu_file.path == tmp_path / "models" / "q.fmu"


def test_not_a_zip(tmp_path):
    fake = tmp_path / "fake.fmu"
    fake.write_text("not a zip")
    one_line_error(QuadformError, r"fake\.fmu: not an FMU \(not a zip file\)", path=str(fake))
    empty = tmp_path / "empty.fmu"
    with zipfile.ZipFile(empty, "w") as zf:
        zf.writestr("readme.txt", "hello")
    one_line_error(QuadformError, r"empty\.fmu: not an FMU \(no modelDescription\.xml", path=str(empty))


def test_no_binary_for_this_platform(fmus, tmp_path):
    def to_windows(name, data):
        return (re.sub(r"^binaries/[^/]+/(.*)\.so$", r"binaries/win64/\1.dll", name), data)

    win = rewrite(fmus["quadrotor_fmi2"], tmp_path / "win.fmu", to_windows)
    msg = one_line_error(QuadformError, r"win\.fmu: no binary for this platform", path=str(win))
    assert "win64" in msg and "fmpy compile" in msg


def test_port_map_names_an_unknown_variable(fmus):
    path = str(fmus["quadrotor_fmi2"])
    msg = one_line_error(QuadformError, r"has no variable 'tau_4'; close matches: ",
                         path=path, port_map={"inputs": {"tau": ["tau_1", "tau_2", "tau_4"]}})
    assert "quadrotor_fmi2.fmu" in msg and "tau_3" in msg and "port_map.inputs.tau" in msg
    msg = one_line_error(QuadformError, r"has no variable 'thetaa'", path=path,
                         port_map={"outputs": {"q": ["phi", "thetaa", "psi"]}})
    assert "theta" in msg
    msg = one_line_error(QuadformError, r"has no variable 'body\.r_0\[4\]'", path=str(fmus["pointmass_fmi3"]),
                         port_map={"outputs": {"r": ["body.r_0[1]", "body.r_0[4]"]}})
    assert "body.r_0[1]" in msg


def test_vector_port_mixing_units(fmus):
    msg = one_line_error(QuadformError, r"vector port mixes units", path=str(fmus["quadrotor_fmi3"]),
                         port_map={"inputs": {"u": ["F", "tau_1"]}})
    assert "F [N]" in msg and "tau_1 [N.m]" in msg and "quadrotor_fmi3.fmu" in msg and "inputs.u" in msg
    msg = one_line_error(QuadformError, r"mixes units", path=str(fmus["pointmass_fmi2"]),
                         port_map={"outputs": {"rv": ["body.r_0[3]", "body.v_0[3]"]}})
    assert "body.v_0[3] [m/s]" in msg


def test_port_map_wrong_causality_and_shape(fmus):
    path = str(fmus["quadrotor_fmi2"])
    one_line_error(QuadformError, r"variable 'F' has causality 'input', not output or local",
                   path=path, port_map={"outputs": {"p": ["x", "F"]}})
    one_line_error(QuadformError, r"variable 'm' has causality 'parameter' \(fixed\), not input; only inputs and tunable parameters can be input ports: set it under 'parameters'",
                   path=path, port_map={"inputs": {"mass": "m"}})
    one_line_error(ParamError, r"port_map must be a mapping with keys 'inputs' and/or 'outputs'",
                   path=path, port_map={"input": {"F": "F"}})
    one_line_error(ParamError, r"port_map\.inputs\.tau: expected a variable name or a non-empty list", path=path,
                   port_map={"inputs": {"tau": []}})
    one_line_error(QuadformError, r"'tau_1' is driven by ports 'a' and 'b'", path=path,
                   port_map={"inputs": {"a": "tau_1", "b": ["tau_1", "tau_2"]}})


def test_bad_parameters(fmus):
    path = str(fmus["quadrotor_fmi2"])
    msg = one_line_error(QuadformError, r"has no variable 'mass'", path=path, parameters={"mass": 3.0})
    assert "quadrotor_fmi2.fmu" in msg
    one_line_error(QuadformError, r"has no variable 'F_mx'; close matches: F_max", path=path, parameters={"F_mx": 3.0})
    one_line_error(ParamError, r"parameters\.m: expects a number \(type Real\), got 'heavy'", path=path,
                   parameters={"m": "heavy"})
    one_line_error(QuadformError, r"input 'F' is driven by port 'F'", path=path,
                   port_map=QUADROTOR_PORT_MAP, parameters={"F": 40.0})
    one_line_error(QuadformError, r"'x' \(output, continuous\) cannot be set before initialisation: its initial is 'calculated'", path=path, parameters={"x": 1.0})


def test_kind_must_be_offered(fmus, tmp_path):
    def cs_only(name, data):
        if name == "modelDescription.xml":
            data = re.sub(rb"<ModelExchange.*?</ModelExchange>\s*", b"", data, flags=re.S)
        return name, data

    cs = rewrite(fmus["pointmass_fmi2"], tmp_path / "cs_only.fmu", cs_only)
    msg = one_line_error(QuadformError, r"does not offer Model Exchange \(kind 'me'\); it offers: cs", path=str(cs), kind="me")
    assert "cs_only.fmu" in msg
    assert isinstance(FmuBlock("auto", path=str(cs)), FmuCoSimBlock)  # default kind: what the FMU offers
    one_line_error(ParamError, r"'step' applies to kind 'cs' only", path=str(fmus["pointmass_fmi2"]), kind="me", step=0.01)
    one_line_error(ParamError, r"parameter 'kind' expects one of 'me', 'cs'", path=str(fmus["pointmass_fmi2"]), kind="xx")


def test_invalid_model_description(fmus, tmp_path):
    def drop_units(name, data):
        if name == "modelDescription.xml":
            data = re.sub(rb"<UnitDefinitions>.*?</UnitDefinitions>\s*", b"", data, flags=re.S)
        return name, data

    bad = rewrite(fmus["quadrotor_fmi3"], tmp_path / "nounits.fmu", drop_units)
    one_line_error(QuadformError, r"nounits\.fmu: invalid modelDescription\.xml: .*unit", path=str(bad))


# -- failures while running -------------------------------------------------------------------
def point_mass_loop(path: Path, kind: str, fail_at: float = 0.5, outputs=None) -> Diagram:
    d = Diagram("fail")
    d.add(Constant("thrust", value=20.0, unit="N"))
    ports = dict(PM_PORTS, outputs=outputs or PM_PORTS["outputs"])
    d.add(FmuBlock("pm", path=str(path), kind=kind, port_map=ports, parameters={"fail_at_time": fail_at}))
    d.connect("thrust.y", "pm.thrust")
    return d


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("kind, call", [("me", "GetDerivatives|GetContinuousStateDerivatives"), ("cs", "DoStep")])
def test_fmu_failing_mid_run(fmus, fmi, kind, call, caplog):
    name = f"pointmass_fmi{fmi}.fmu"
    built = point_mass_loop(fmus[f"pointmass_fmi{fmi}"], kind).build()
    with caplog.at_level(logging.ERROR, logger="quadform.fmu"), pytest.raises(SimulationError) as info:
        Simulator(built, SolverOptions(t_stop=2.0, dt=1e-3)).run()
    e = info.value
    msg = str(e)
    assert name in msg and re.search(rf"fmi{fmi}({call}) returned fmi{fmi}Error", msg), msg
    assert "fail_at_time exceeded" in msg  # the FMU's own message is attached
    assert 0.5 <= e.t <= 0.5011, e.t
    assert re.match(r"t=0\.50*\d* s: ", msg), msg
    assert e.exit_code == 1
    assert e.result.t[-1] == pytest.approx(0.5, abs=1.1e-3)  # the run up to the failure is kept
    assert built.block("pm")._fmu is None  # stop() freed the instance
    assert any("fail_at_time exceeded" in r.getMessage() and name in r.getMessage() for r in caplog.records)


@pytest.mark.parametrize("fmi", [2, 3])
def test_failure_reading_a_computed_output_names_the_get_call(fmus, fmi):
    """body.a_0 is computed by the model, so reading it fails too (GetReal / GetFloat64)."""
    d = point_mass_loop(fmus[f"pointmass_fmi{fmi}"], "me", outputs={"a": "body.a_0[3]"})
    with pytest.raises(SimulationError, match=rf"fmi{fmi}Get(Real|Float64) returned fmi{fmi}Error"):
        Simulator(d.build(), SolverOptions(t_stop=1.0, dt=1e-3)).run()


def test_failure_during_initialisation(fmus):
    with pytest.raises(SimulationError, match=r"fmi2ExitInitializationMode returned fmi2Error: parameter solver\.fixedStep must be > 0"):
        FmuBlock("b", path=str(fmus["pointmass_fmi2"]), parameters={"solver.fixedStep": -1.0})


def test_no_failure_before_fail_at_time(fmus):
    r = Simulator(point_mass_loop(fmus["pointmass_fmi3"], "cs", fail_at=10.0).build(), SolverOptions(t_stop=1.0, dt=1e-3)).run()
    assert np.isfinite(r["pm.r"]).all() and r.t[-1] == pytest.approx(1.0)


# -- an FMU file is read once while unchanged (issue 14) ---------------------------------------
def test_an_unchanged_fmu_file_is_read_once_an_edited_one_again(fmus, tmp_path, monkeypatch):
    from quadform import layering
    from quadform.fmu.loader import open_fmu

    p = tmp_path / "m.fmu"
    shutil.copy(fmus["quadrotor_fmi2"], p)
    # just written: within the racy window its stat signature cannot vouch for it, so it is read again
    assert open_fmu(p) is not open_fmu(p)
    monkeypatch.setattr(layering, "RACY_NS", 0)
    first = open_fmu(p)
    assert open_fmu(str(p)) is first and open_fmu("m.fmu", base_dir=tmp_path) is first
    shutil.copy(fmus["pointmass_fmi3"], p)  # another model under the same name
    second = open_fmu(p)
    assert second is not first and second.fmi == 3 and first.fmi == 2
    p.unlink()
    with pytest.raises(QuadformError, match="FMU file not found"):
        open_fmu(p)


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("kind", ["me", "cs"])
@pytest.mark.parametrize("fail_at", [10.0, 0.5])
def test_a_dropped_fmu_block_is_collected_its_files_removed(fmus, fmi, kind, fail_at):
    """The block keeps its loaded library between runs; that must not keep the block alive (an
    FMI 3 instance's log callback is a method of the block), after a run or a failed one."""
    import gc
    import weakref

    d = point_mass_loop(fmus[f"pointmass_fmi{fmi}"], kind, fail_at=fail_at)
    block = d.elements["pm"]
    ref, unzipdir = weakref.ref(block), Path(block._unzipdir)
    try:
        Simulator(d.build(), SolverOptions(t_stop=1.0, dt=1e-3)).run()
    except SimulationError:
        assert fail_at < 1.0
    assert unzipdir.is_dir()
    del d, block
    gc.collect()
    assert ref() is None and not unzipdir.exists()

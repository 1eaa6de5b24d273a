"""SSP export and import: import(export(x)) runs bit-identically to x (ME and CS components, a
linear transformation, every parameter type); the exported files conform to the SSP schemas."""
from __future__ import annotations

import os
import zipfile

import numpy as np
import pytest
import yaml
from lxml import etree

import quadform
from quadform.ssp import export_ssp, import_ssp, load
from quadform.ssp.archive import schema
from tests.support.cli import one_error_line
from tests.support.cli import quadform as cli

from .conftest import DATA


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> tuple:
    tmp = tmp_path_factory.mktemp("rt")
    ssp = export_ssp(DATA / "fmu_system.yaml", tmp / "sys.ssp")
    yml = import_ssp(ssp, tmp / "imported" / "sys.yaml")
    return ssp, yml


def _same_run(a, b) -> None:
    assert sorted(a.paths()) == sorted(b.paths())
    assert np.array_equal(a.t, b.t)
    for p in a.paths():
        assert np.array_equal(a[p], b[p]), p


def test_archive_holds_ssd_ssv_and_fmus_valid_against_the_schemas(exported):
    ssp, _ = exported
    with zipfile.ZipFile(ssp) as z:
        names = set(z.namelist())
        assert names == {"SystemStructure.ssd", "resources/parameters.ssv", "resources/tunable_fmi2.fmu",
                         "resources/quadrotor_fmi2.fmu", "resources/stair_fmi2.fmu", "resources/typesdemo_fmi2.fmu"}
        assert schema("ssd").validate(etree.fromstring(z.read("SystemStructure.ssd")))
        assert schema("ssv").validate(etree.fromstring(z.read("resources/parameters.ssv")))
        ssd = z.read("SystemStructure.ssd").decode()
    assert '<ssc:LinearTransformation factor="42.0" offset="0.5"/>' in ssd
    assert 'implementation="ModelExchange"' in ssd and 'implementation="CoSimulation"' in ssd


def test_imported_scenario_restores_blocks_ports_and_parameters(exported):
    _, yml = exported
    doc = yaml.safe_load(yml.read_text())
    assert doc["time"] == {"stop": 2.0, "step": 0.001} and doc["log"] == {"every": 0.01}
    assert doc["blocks"]["air"]["params"]["port_map"]["outputs"]["p"] == ["x", "y", "z"]
    assert doc["blocks"]["demo"]["params"]["parameters"] == {"bool_in": True, "enum_in": "Fast", "label": "hello"}
    assert doc["blocks"]["thrust"] == {"type": "ssp_linear",
                                       "params": {"factor": 42.0, "offset": 0.5, "unit_in": "1", "unit_out": "N"}}
    assert {"src.y -> thrust.u", "thrust.y -> air.u", "thrust.y -> air.dz"} <= set(doc["connections"])  # one block, two ports


def test_import_of_export_runs_bit_identically(exported):
    ssp, yml = exported
    a = quadform.run(DATA / "fmu_system.yaml")
    assert a.meta["engine"] == "compiled"
    b = quadform.run(yml)
    _same_run(a, b)
    c = quadform.run(load(ssp))  # what `quadform run SYSTEM.ssp` runs
    assert c.meta["engine"] == "compiled"
    _same_run(a, c)
    _same_run(a, quadform.run(str(ssp)))  # the one loader front-end takes the archive itself
    assert a["demo.int_out"][-1] == 6.0 and a["thrust.y"][0] == 42.0 * a["src.y"][0] + 0.5


FMI3 = [f'{b}.path="@{m}_fmi3.fmu"' for b, m in (("src", "tunable"), ("air", "quadrotor"), ("count", "stair"), ("demo", "typesdemo"))]


@pytest.mark.parametrize("sets", [["air.kind=cs", "demo.kind=cs"], FMI3], ids=["all_cs", "fmi3"])
def test_cosimulation_and_fmi3_round_trips_are_bit_identical(tmp_path, sets):
    ssp = export_ssp(DATA / "fmu_system.yaml", tmp_path / "x.ssp", sets)
    ssd = zipfile.ZipFile(ssp).read("SystemStructure.ssd")
    if "fmi3" in sets[0]:
        assert b'source="resources/quadrotor_fmi3.fmu"' in ssd
    else:
        assert b'implementation="ModelExchange"' not in ssd
    _same_run(quadform.run(DATA / "fmu_system.yaml", sets), quadform.run(load(ssp)))


def test_cli_export_import_run(tmp_path):
    ssp = tmp_path / "sys.ssp"
    p = cli(["ssp", "export", DATA / "fmu_system.yaml", "-o", ssp])
    assert p.returncode == 0, p.stderr
    assert ssp.is_file()
    umask = os.umask(0)
    os.umask(umask)
    assert ssp.stat().st_mode & 0o777 == 0o666 & ~umask  # the mode of any new file, not mkstemp's 0600
    p = cli(["ssp", "import", ssp, "-o", tmp_path / "out" / "sys.yaml"])
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "out" / "sys_fmus" / "resources" / "quadrotor_fmi2.fmu").is_file()
    p = cli(["run", ssp, "--set", "time.stop=0.5", "--summary", tmp_path / "s.json"])
    assert p.returncode == 0, p.stderr
    assert "scenario fmu_system: t_end = 0.5 s" in p.stdout and "engine: compiled" in p.stdout
    p = cli(["validate", ssp])
    assert p.returncode == 0 and "ok (5 blocks" in p.stdout, p.stderr


def test_export_refuses_a_block_that_is_not_an_fmu(tmp_path, root):
    out = tmp_path / "iva.ssp"
    p = cli(["ssp", "export", root / "scenarios" / "paper_iv_a_fmu.yaml", "-o", out])
    assert p.returncode == 2
    msg = one_error_line(p)
    assert msg.startswith(f"error: {root / 'scenarios' / 'paper_iv_a.yaml'}:"), msg
    assert "block 'leader' (leader_iv_a) cannot be exported to SSP: it is not an FMU" in msg
    assert not out.exists()


def test_export_refuses_an_array_port_and_a_folder_as_output(tmp_path):
    sc = tmp_path / "arrays.yaml"
    sc.write_text("time: {stop: 0.1, step: 0.01}\nblocks:\n  a: {type: fmu, params: {path: '@arrays_fmi3.fmu', "
                  "port_map: {inputs: {}, outputs: {y: y}}}}\n")
    p = cli(["ssp", "export", sc, "-o", tmp_path / "a.ssp"])
    assert p.returncode == 2
    assert one_error_line(p).startswith(f"error: {sc}:3: block 'a' (fmu) cannot be exported to SSP: port 'y' is an "
                                        "FMI 3 array; SSP 1.0 connectors are scalars")
    p = cli(["ssp", "export", DATA / "fmu_system.yaml", "-o", tmp_path])
    assert p.returncode == 2 and "-o" in one_error_line(p) and str(tmp_path) in p.stderr


def test_nested_scenario_exports_flat_and_runs_the_same(tmp_path):
    sc = tmp_path / "nested.yaml"
    sc.write_text(f"extends: {DATA / 'fmu_system.yaml'}\nsubsystems:\n  pair:\n    outputs: {{y: s.y}}\n    blocks:\n"
                  "      s: {type: fmu, params: {path: '@tunable_fmi2.fmu', kind: cs, port_map: {inputs: {}, outputs: {y: y}},"
                  " parameters: {k: 0.5, b: 0.2, offset: 0.1}}}\n"
                  "blocks:\n  src: {$replace: {type: pair}}\n")
    a = quadform.run(sc)
    b = quadform.run(load(export_ssp(sc, tmp_path / "n.ssp")))
    assert "src.s.y" in a.paths() and "src_s.y" in b.paths()
    assert sorted(a.paths()) == sorted(p.replace("src_s", "src.s") for p in b.paths())
    for p in a.paths():
        assert np.array_equal(a[p], b[p.replace("src.s", "src_s")]), p


def test_communication_steps_round_trip_and_a_sampled_me_fmu_is_refused(tmp_path):
    sc = tmp_path / "steps.yaml"
    sc.write_text(f"extends: {DATA / 'fmu_system.yaml'}\nblocks:\n  count: {{sample_time: 0.01}}\n"
                  "  src: {params: {step: 0.002}}\n")
    b = load(export_ssp(sc, tmp_path / "s.ssp"))
    assert b.doc["blocks"]["count"]["params"]["step"] == 0.01 and b.doc["blocks"]["src"]["params"]["step"] == 0.002
    a = quadform.run(sc)
    assert not np.array_equal(a["demo.x"], quadform.run(DATA / "fmu_system.yaml")["demo.x"])  # the steps matter
    _same_run(a, quadform.run(b))
    sc.write_text(sc.read_text() + "  air: {sample_time: 0.01}\n")
    p = cli(["ssp", "export", sc, "-o", tmp_path / "x.ssp"])
    assert p.returncode == 2
    assert one_error_line(p) == (f"error: {sc}:5: block 'air' (fmu) cannot be exported to SSP: a sampled FMU "
                                 "(sample_time) has no SSP 1.0 form; drop its sample_time (a Co-Simulation FMU's "
                                 "'step' sets its communication step)")
